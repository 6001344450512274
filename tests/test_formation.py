"""Formation offsets (Section 4) and the communication graph (Section 2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from auvdmpc.formation import (
    CommunicationGraph,
    complete,
    default_paper_graph,
    formation_offsets,
    nearest_k,
    relative_offsets,
    ring,
)

# Section 4 of the paper, as printed (AUV numbers 1..4).
PAPER_R_F = {
    1: [0, 0, 6.5, 0, 0],
    2: [0, -7.5, 0, 0, 0],
    3: [0, 0, -6.5, 0, 0],
    4: [0, 7.5, 0, 0, 0],
}
PAPER_R_IJ = {
    (1, 2): [0, 7.5, 6.5, 0, 0],
    (1, 3): [0, 0, 13, 0, 0],
    (1, 4): [0, -7.5, 6.5, 0, 0],
    (2, 3): [0, -7.5, 6.5, 0, 0],
    (2, 4): [0, -15, 0, 0, 0],
    (3, 4): [0, -7.5, -6.5, 0, 0],
}


def test_diamond_is_the_papers():
    r_f = formation_offsets("diamond", 4)
    for i, row in PAPER_R_F.items():
        np.testing.assert_array_equal(r_f[i - 1], row)


def test_relative_offsets_match_section_4():
    r_f = formation_offsets("diamond", 4)
    r_ij = relative_offsets(r_f)
    assert r_ij.shape == (4, 4, 5)
    for i in range(4):
        for j in range(4):
            np.testing.assert_array_equal(r_ij[i, j], r_f[i] - r_f[j])
    # Every printed value, r_ij = -r_ji, agrees with r_if - r_jf (docs/decisions.md "Reference and
    # formation"); r_23 = [0, -7.5, 6.5] is r_2f - r_3f = [0, -7.5, 0] - [0, 0, -6.5].
    for (i, j), printed in PAPER_R_IJ.items():
        np.testing.assert_array_equal(r_ij[i - 1, j - 1], printed)
        np.testing.assert_array_equal(r_ij[j - 1, i - 1], -np.asarray(printed, dtype=float))
    np.testing.assert_array_equal(np.einsum("iik->ik", r_ij), np.zeros((4, 5)))


@pytest.mark.parametrize("kind", ["line", "wedge", "circle", "grid"])
@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 13])
def test_generated_shapes_are_centred_and_separated(kind, n):
    spacing = 6.0
    r_f = formation_offsets(kind, n, spacing=spacing)
    assert r_f.shape == (n, 5)
    np.testing.assert_allclose(r_f.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_array_equal(r_f[:, 3:], 0.0)
    if n > 1:
        pos = r_f[:, :3]
        dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
        np.fill_diagonal(dist, np.inf)
        nearest = dist.min(axis=1)
        if kind == "circle":
            # Chord between neighbours on a circle of radius `spacing`.
            np.testing.assert_allclose(nearest, 2 * spacing * np.sin(np.pi / n), rtol=1e-12)
        else:
            np.testing.assert_allclose(nearest.min(), spacing, rtol=1e-12)


def test_line_and_circle_layouts():
    np.testing.assert_allclose(formation_offsets("line", 3, spacing=5.0)[:, 1], [-5.0, 0.0, 5.0])
    circle = formation_offsets("circle", 6, spacing=10.0)
    np.testing.assert_allclose(np.linalg.norm(circle[:, :3], axis=1), 10.0)
    wedge = formation_offsets("wedge", 5, spacing=4.0)
    # Apex ahead of everyone else; left and right wings mirror each other.
    assert np.all(wedge[0, 0] > wedge[1:, 0])
    np.testing.assert_allclose(wedge[1, 1], -wedge[2, 1])


def test_explicit_offsets():
    r_f = formation_offsets("explicit", 2, offsets=[[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(r_f, [[1, 2, 3, 0, 0], [4, 5, 6, 0, 0]])
    r_f5 = formation_offsets("explicit", 1, offsets=[[1, 2, 3, 0.1, 0.2]])
    np.testing.assert_array_equal(r_f5, [[1, 2, 3, 0.1, 0.2]])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("diamond", 5), "exactly 4"),
        (("hexagon", 4), "formation.kind"),
        (("line", 0), "n_auv"),
        (("explicit", 2), "offsets"),
        (("explicit", 3, 7.5, [[0, 0, 0], [1, 0, 0]]), "expected 3 rows"),
        (("explicit", 2, 7.5, [[0, 0], [1, 0]]), "offsets"),
        (("explicit", 3, 7.5, [[0, 0, 0], [1, 0, 0], [0, 0, 0]]), r"AUV 1 and AUV 3"),
        (("line", 3, -1.0), "spacing"),
    ],
)
def test_invalid_formations(args, match):
    with pytest.raises(ValueError, match=match):
        formation_offsets(*args)


def test_default_graph_is_the_papers():
    g = default_paper_graph()
    a = g.adjacency
    expected = np.zeros((4, 4))
    for i, j in ((2, 1), (3, 2), (4, 3), (1, 4)):  # a_21 = a_32 = a_43 = a_14 = 1
        expected[i - 1, j - 1] = 1.0
    np.testing.assert_array_equal(a, expected)
    assert g.hears_leader.tolist() == [True] * 4
    assert [g.neighbours(i) for i in range(4)] == [[3], [0], [1], [2]]
    assert g.weight(1, 0) == 1.0
    assert g.weight(0, 1) == 0.0
    with pytest.raises(ValueError):
        a[0, 0] = 1.0  # read-only


def test_graph_validation_errors():
    with pytest.raises(ValueError, match="square"):
        CommunicationGraph(np.zeros((2, 3)), [True, True])
    with pytest.raises(ValueError, match="self-loop at AUV 2"):
        CommunicationGraph([[0, 1], [1, 1]], [True, True])
    with pytest.raises(ValueError, match=">= 0"):
        CommunicationGraph([[0, -1], [1, 0]], [True, True])
    with pytest.raises(ValueError, match="hears_leader"):
        CommunicationGraph([[0, 1], [1, 0]], [True])
    # Only AUV 1 hears the leader; AUV 2 hears 1, but AUVs 3 and 4 only hear each other.
    adj = np.zeros((4, 4))
    adj[1, 0] = adj[2, 3] = adj[3, 2] = 1.0
    with pytest.raises(ValueError, match=r"\[3, 4\] cannot be reached"):
        CommunicationGraph(adj, [True, False, False, False])
    # Direction matters: a_12 = 1 (1 hears 2) does not carry the leader from 1 to 2.
    with pytest.raises(ValueError, match=r"\[2\] cannot be reached"):
        CommunicationGraph([[0, 1], [0, 0]], [True, False])
    assert CommunicationGraph([[0, 0], [1, 0]], [True, False]).neighbours(1) == [0]


def test_ring_reaches_everyone_through_one_leader_link():
    g = ring(6, hears_leader=[False, False, True, False, False, False])
    assert all(g.neighbours(i) == [(i - 1) % 6] for i in range(6))


def test_complete_and_nearest_k():
    g = complete(4)
    assert g.adjacency.sum() == 12
    r_f = formation_offsets("line", 5, spacing=2.0)
    nk = nearest_k(r_f, 2)
    assert nk.neighbours(0) == [1, 2]
    assert nk.neighbours(2) == [1, 3]
    assert nk.neighbours(4) == [2, 3]
    with pytest.raises(ValueError, match="k:"):
        nearest_k(r_f, 5)
    single = ring(1)
    assert single.neighbours(0) == []
