"""Reference trajectories: eq. (66), tangent attitude, analytic derivatives, continuity."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from auvdmpc.reference import Helix, Lemniscate, Line, Waypoints, make_reference

SQUARE = [[0.0, 0.0, 0.0], [40.0, 0.0, -4.0], [40.0, 40.0, -4.0], [0.0, 40.0, 0.0]]


def _references():
    return {
        "helix": Helix(),
        "helix_cw": Helix(radius=12.0, omega=-0.05, z0=2.0, z_rate=0.1, x0=3.0, y0=-4.0),
        "line": Line(start=(1.0, 2.0, 3.0), velocity=(0.5, -1.0, 0.2)),
        "lemniscate": Lemniscate(a=25.0, omega=0.02, center=(5.0, -5.0), z=-8.0),
        "lemniscate_neg": Lemniscate(a=10.0, omega=-0.07),
        "waypoints": Waypoints(points=SQUARE, speed=1.2, corner_radius=6.0),
    }


REFS = _references()


def test_helix_default_is_eq_66():
    t = np.linspace(0.0, 600.0, 301)
    eta, eta_dot, _ = Helix().evaluate(t)
    np.testing.assert_allclose(eta[:, 0], 30.0 * np.cos(0.005 * np.pi * t), atol=1e-12)
    np.testing.assert_allclose(eta[:, 1], 30.0 * np.sin(0.005 * np.pi * t), atol=1e-12)
    np.testing.assert_allclose(eta[:, 2], -0.05 * t - 3.0, atol=1e-12)
    # Tangent: psi = w t + pi/2 (unwrapped), theta = atan2(0.05, R w) (climbing, NED).
    np.testing.assert_allclose(eta[:, 4], 0.005 * np.pi * t + np.pi / 2, atol=1e-12)
    np.testing.assert_allclose(eta[:, 3], math.atan2(0.05, 30.0 * 0.005 * np.pi), atol=1e-12)
    np.testing.assert_allclose(eta_dot[:, 4], 0.005 * np.pi, atol=1e-12)
    assert make_reference("helix") == Helix()


@pytest.mark.parametrize("name", sorted(REFS))
def test_attitude_is_the_path_tangent(name):
    t = np.linspace(-50.0, 400.0, 997)
    eta, eta_dot, _ = REFS[name].evaluate(t)
    heading = np.arctan2(eta_dot[:, 1], eta_dot[:, 0])
    wrapped = np.angle(np.exp(1j * (eta[:, 4] - heading)))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-10)
    pitch = np.arctan2(-eta_dot[:, 2], np.hypot(eta_dot[:, 0], eta_dot[:, 1]))
    np.testing.assert_allclose(eta[:, 3], pitch, atol=1e-12)


@pytest.mark.parametrize("name", sorted(REFS))
def test_derivatives_match_central_differences(name):
    ref = REFS[name]
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(-20.0, 300.0, 200))
    h = 1e-3
    eta, eta_dot, eta_ddot = ref.evaluate(t)
    ep, edp, _ = ref.evaluate(t + h)
    em, edm, _ = ref.evaluate(t - h)
    fd1 = (ep - em) / (2 * h)
    fd2 = (edp - edm) / (2 * h)
    # O(h^2) truncation; the waypoint blends have larger higher derivatives (short corners).
    tol = 2e-7 if name == "waypoints" else 2e-8
    np.testing.assert_allclose(eta_dot, fd1, atol=tol)
    np.testing.assert_allclose(eta_ddot, fd2, atol=tol)
    # Second derivative also from the positions, independently of eta_dot (round-off
    # eps |eta| / h^2 ~ 1e-7 dominates here).
    np.testing.assert_allclose(eta_ddot, (ep - 2 * eta + em) / h**2, atol=5e-7)


@pytest.mark.parametrize("name", sorted(REFS))
def test_psi_is_continuous_and_independent_of_the_request(name):
    ref = REFS[name]
    t = np.linspace(-100.0, 1500.0, 160_001)
    eta, eta_dot, _ = ref.evaluate(t)
    dt = t[1] - t[0]
    # A jump of 2 pi (a wrap) would dwarf this bound: |dpsi| <= max|psi_dot| dt (+ O(dt^2)).
    bound = np.abs(eta_dot[:, 4]).max() * dt * 1.01 + 1e-12
    assert np.abs(np.diff(eta[:, 4])).max() <= bound
    # Same t, same psi, whatever else is asked with it.
    for k in (0, 12345, 80_000, 160_000):
        alone, _, _ = ref.evaluate(t[k])
        assert alone.shape == (1, 5)
        np.testing.assert_array_equal(alone[0], eta[k])
    few, _, _ = ref.evaluate(t[::1000])
    np.testing.assert_array_equal(few, eta[::1000])


def test_waypoints_are_c2_including_attitude():
    ref = REFS["waypoints"]
    t = np.linspace(-10.0, 160.0, 340_001)
    eta, eta_dot, eta_ddot = ref.evaluate(t)
    # With circular arcs psi_dot would jump by speed / radius = 0.2 rad/s at every corner and
    # the position acceleration by speed^2 / radius; here every derivative varies by O(dt).
    for arr in (eta, eta_dot, eta_ddot):
        assert np.abs(np.diff(arr, axis=0)).max() < 1e-3
    assert np.abs(eta_ddot[:, 4]).max() > 1e-2  # the corners do turn


def test_waypoints_geometry():
    ref = REFS["waypoints"]
    pts = np.array(SQUARE)
    t = np.linspace(-10.0, 200.0, 20_001)
    eta, eta_dot, _ = ref.evaluate(t)
    speed = np.linalg.norm(eta_dot[:, :3], axis=1)
    assert speed.max() == pytest.approx(1.2, rel=1e-12)
    # Mid-corner dip to speed cos(phi / 2); the corners turn by at most 90 degrees here.
    assert speed.min() >= 1.2 * math.cos(math.pi / 4) - 1e-12
    at0, _, _ = ref.evaluate(0.0)
    np.testing.assert_allclose(at0[0, :3], pts[0], atol=1e-12)
    # Far along, the path continues straight along the last segment through the last waypoint.
    late, late_dot, _ = ref.evaluate([500.0, 600.0])
    d_last = (pts[3] - pts[2]) / np.linalg.norm(pts[3] - pts[2])
    np.testing.assert_allclose(late_dot[:, :3], np.tile(1.2 * d_last, (2, 1)), atol=1e-12)
    off = late[:, :3] - pts[2]
    np.testing.assert_allclose(np.cross(off, d_last), 0.0, atol=1e-9)
    # Every sample is on a segment or inside the corner blend region near its waypoint.
    straight = speed > 1.2 * (1 - 1e-12)
    seg_dist = np.full(t.shape, np.inf)
    for a, b in itertools.pairwise(pts):
        d = (b - a) / np.linalg.norm(b - a)
        rel = eta[:, :3] - a
        seg_dist = np.minimum(seg_dist, np.linalg.norm(rel - np.outer(rel @ d, d), axis=1))
    assert seg_dist[straight].max() < 1e-9


def test_waypoints_unwrap_through_several_left_turns():
    # Two counter-clockwise square laps: 8 left turns of pi / 2, so psi gains 4 pi unwrapped.
    lap = [[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [30.0, 30.0, 0.0], [0.0, 30.0, 0.0]]
    pts = [*lap, *lap, [0.0, 0.0, 0.0], [30.0, 0.0, 0.0]]
    ref = Waypoints(points=pts, speed=1.0, corner_radius=5.0)
    eta, _, _ = ref.evaluate([0.0, 1000.0])
    assert eta[1, 4] - eta[0, 4] == pytest.approx(8 * np.pi / 2, abs=1e-9)


def test_lemniscate_is_gerono_and_psi_periodic():
    ref = Lemniscate(a=25.0, omega=0.02, center=(5.0, -5.0), z=-8.0)
    period = 2 * np.pi / 0.02
    t = np.linspace(0.0, period, 2001)
    eta, _, _ = ref.evaluate(t)
    x, y = eta[:, 0] - 5.0, eta[:, 1] + 5.0
    np.testing.assert_allclose(x**4, 25.0**2 * (x**2 - y**2), atol=1e-8)
    np.testing.assert_allclose(eta[:, 2], -8.0)
    later, _, _ = ref.evaluate(t + 3 * period)
    np.testing.assert_allclose(later[:, 4], eta[:, 4], atol=1e-9)
    assert np.ptp(eta[:, 4]) < 2 * np.pi
    # The depth may come with the centre instead (as a scenario's 3-D centre gives it).
    assert Lemniscate(a=25.0, omega=0.02, center=(5.0, -5.0, -8.0)) == ref
    with pytest.raises(ValueError, match=r"lemniscate\.z"):
        Lemniscate(a=25.0, omega=0.02, center=(5.0, -5.0, -8.0), z=1.0)


def test_line_is_constant_velocity():
    ref = Line(start=(1.0, 2.0, 3.0), velocity=(0.5, -1.0, 0.2))
    eta, eta_dot, eta_ddot = ref.evaluate(np.array([0.0, 10.0]))
    np.testing.assert_allclose(eta[1, :3], [6.0, -8.0, 5.0])
    np.testing.assert_allclose(eta_dot[:, :3], [[0.5, -1.0, 0.2]] * 2)
    np.testing.assert_array_equal(eta_ddot, np.zeros((2, 5)))
    assert eta[0, 4] == pytest.approx(math.atan2(-1.0, 0.5))


@pytest.mark.parametrize(
    ("kind", "params", "match"),
    [
        ("spiral", {}, "reference.kind"),
        ("helix", {"radius": -1.0}, "helix.radius"),
        ("helix", {"omega": 0.0}, "helix.omega"),
        ("helix", {"bogus": 1.0}, "reference.helix"),
        ("line", {"start": (0, 0, 0), "velocity": (0, 0, 1)}, "line.velocity"),
        ("lemniscate", {"a": 0.0, "omega": 1.0}, "lemniscate.a"),
        ("waypoints", {"points": [[0, 0, 0]], "speed": 1, "corner_radius": 1}, "points"),
        (
            "waypoints",
            {"points": [[0, 0, 0], [0, 0, 0], [1, 0, 0]], "speed": 1, "corner_radius": 1},
            "coincide",
        ),
        (
            "waypoints",
            {"points": [[0, 0, 0], [0, 0, 5], [1, 0, 5]], "speed": 1, "corner_radius": 1},
            "vertical",
        ),
        (
            "waypoints",
            {"points": [[0, 0, 0], [10, 0, 0], [0, 0, 0]], "speed": 1, "corner_radius": 1},
            "reverses",
        ),
        ("waypoints", {"points": SQUARE, "speed": 1, "corner_radius": 30.0}, "at most"),
        ("waypoints", {"points": SQUARE, "speed": 0.0, "corner_radius": 1.0}, "speed"),
    ],
)
def test_invalid_references_are_rejected(kind, params, match):
    with pytest.raises(ValueError, match=match):
        make_reference(kind, **params)


def test_bad_times_are_rejected():
    with pytest.raises(ValueError, match="t:"):
        Helix().evaluate(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="t:"):
        Helix().evaluate([0.0, np.nan])
