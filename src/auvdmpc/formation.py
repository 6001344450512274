"""Formation geometry (offsets r_if, r_ij) and the directed communication graph.

Offsets (docs/decisions.md "Reference and formation"): AUV i's desired pose is
``y_if = eta_r + r_if`` and its desired pose relative to neighbour j is
``y_ij = y_j + r_ij`` with ``r_ij = r_if - r_jf``. Offsets are in the earth frame and have
zero angle components.

Graph (Section 2.2; docs/decisions.md "Communication"): ``a_ij > 0`` means AUV i hears AUV j
(information flows j -> i, so N_i = {j : a_ij > 0}). Every AUV must be reachable from the
virtual leader through AUVs that hear it.

AUVs are numbered from 0 in code (array rows) and from 1 in messages, as in the paper.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

FORMATION_KINDS = ("diamond", "line", "wedge", "circle", "grid", "explicit")

#: Minimum distance between two formation slots [m]; closer counts as the same slot.
SLOT_TOLERANCE = 1e-9

#: Paper's diamond (Section 4) for spacing 7.5 m: [x, y, z] of r_1f .. r_4f.
_PAPER_DIAMOND = np.array(
    [[0.0, 0.0, 6.5], [0.0, -7.5, 0.0], [0.0, 0.0, -6.5], [0.0, 7.5, 0.0]],
)
_PAPER_SPACING = 7.5


def _check_n(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
        raise ValueError(f"formation.n_auv: expected an integer >= 1, got {n!r}")
    return int(n)


def _centred(positions: FloatArray) -> FloatArray:
    return positions - positions.mean(axis=0)


def _line(n: int, spacing: float) -> FloatArray:
    pos = np.zeros((n, 3))
    pos[:, 1] = np.arange(n) * spacing
    return _centred(pos)


def _wedge(n: int, spacing: float) -> FloatArray:
    # Apex first, then alternately right (-y) and left (+y) along two wings at 45 degrees
    # from the track, `spacing` apart along each wing.
    pos = np.zeros((n, 3))
    arm = spacing / math.sqrt(2.0)
    for i in range(1, n):
        rank = (i + 1) // 2
        side = -1.0 if i % 2 else 1.0
        pos[i, 0] = -rank * arm
        pos[i, 1] = side * rank * arm
    return _centred(pos)


def _circle(n: int, spacing: float) -> FloatArray:
    pos = np.zeros((n, 3))
    if n > 1:
        angle = 2.0 * np.pi * np.arange(n) / n
        pos[:, 0] = spacing * np.cos(angle)
        pos[:, 1] = spacing * np.sin(angle)
    return pos


def _grid(n: int, spacing: float) -> FloatArray:
    cols = math.ceil(math.sqrt(n))
    idx = np.arange(n)
    pos = np.zeros((n, 3))
    pos[:, 0] = -(idx // cols) * spacing
    pos[:, 1] = (idx % cols) * spacing
    return _centred(pos)


def _explicit(n: int, offsets: object) -> FloatArray:
    if offsets is None:
        raise ValueError("formation.offsets: required for kind 'explicit', got None")
    arr = np.asarray(offsets, dtype=float)
    if arr.ndim != 2 or arr.shape[1] not in (3, 5):
        raise ValueError(
            "formation.offsets: expected one [x, y, z] or [x, y, z, theta, psi] row per AUV, "
            f"got shape {arr.shape}"
        )
    if arr.shape[0] != n:
        raise ValueError(f"formation.offsets: expected {n} rows (n_auv), got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("formation.offsets: every value must be finite")
    out = np.zeros((n, 5))
    out[:, : arr.shape[1]] = arr
    return out


def formation_offsets(
    kind: str, n: int, spacing: float = _PAPER_SPACING, offsets: ArrayLike | None = None
) -> FloatArray:
    """Earth-frame formation offsets r_if of every AUV.

    Parameters
    ----------
    kind : {'diamond', 'line', 'wedge', 'circle', 'grid', 'explicit'}
        * ``'diamond'``: the paper's Section 4 configuration, N = 4 only:
          r_1f = [0, 0, 6.5], r_2f = [0, -7.5, 0], r_3f = [0, 0, -6.5], r_4f = [0, 7.5, 0]
          for ``spacing`` 7.5 m (other spacings scale it).
        * ``'line'``: abreast along the earth y axis.
        * ``'wedge'``: a V with the first AUV at the apex (ahead, +x) and the others
          alternately on the right and left wings, 45 degrees from the x axis.
        * ``'circle'``: evenly on a horizontal circle of radius ``spacing``.
        * ``'grid'``: rows of ``ceil(sqrt(N))`` in the horizontal plane.
        * ``'explicit'``: ``offsets`` as given.

        line, wedge, circle and grid work for any N and are centred on the leader (their
        centroid is eta_r).
    n : int
        Number of AUVs, >= 1.
    spacing : float
        Distance between neighbouring slots [m] (radius for ``'circle'``), > 0.
    offsets : array_like, shape (N, 3) or (N, 5), optional
        Rows ``[x, y, z]`` or ``[x, y, z, theta, psi]`` for ``'explicit'``.

    Returns
    -------
    ndarray, shape (N, 5)
        r_if, angle components zero unless given explicitly.

    Raises
    ------
    ValueError
        Unknown kind, diamond with N != 4, bad spacing or offsets, or two AUVs on the same
        slot (closer than ``SLOT_TOLERANCE``).
    """
    n_auv = _check_n(n)
    spacing_val = float(spacing)
    if not math.isfinite(spacing_val) or spacing_val <= 0:
        raise ValueError(f"formation.spacing: expected a finite value > 0, got {spacing!r}")
    if kind == "explicit":
        r_f = _explicit(n_auv, offsets)
    else:
        if kind == "diamond":
            if n_auv != 4:
                raise ValueError(
                    f"formation.n_auv: the paper's diamond has exactly 4 AUVs, got {n_auv}; "
                    "use line, wedge, circle, grid or explicit for other fleet sizes"
                )
            pos = _PAPER_DIAMOND * (spacing_val / _PAPER_SPACING)
        elif kind == "line":
            pos = _line(n_auv, spacing_val)
        elif kind == "wedge":
            pos = _wedge(n_auv, spacing_val)
        elif kind == "circle":
            pos = _circle(n_auv, spacing_val)
        elif kind == "grid":
            pos = _grid(n_auv, spacing_val)
        else:
            raise ValueError(
                f"formation.kind: unknown kind {kind!r}; expected one of {list(FORMATION_KINDS)}"
            )
        r_f = np.zeros((n_auv, 5))
        r_f[:, :3] = pos
    _check_distinct_slots(r_f)
    return r_f


def _check_distinct_slots(r_f: FloatArray) -> None:
    pos = r_f[:, :3]
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    np.fill_diagonal(dist, np.inf)
    close = np.argwhere(dist < SLOT_TOLERANCE)
    if close.size:
        i, j = sorted(int(k) for k in close[0])
        raise ValueError(
            f"formation.offsets: AUV {i + 1} and AUV {j + 1} (rows {i} and {j}) share the slot "
            f"{pos[i].tolist()}; every AUV needs its own position"
        )


def relative_offsets(r_f: ArrayLike) -> FloatArray:
    """Relative offsets ``r_ij = r_if - r_jf`` (docs/decisions.md "Reference and formation").

    Parameters
    ----------
    r_f : array_like, shape (N, 5)
        Formation offsets r_if.

    Returns
    -------
    ndarray, shape (N, N, 5)
        ``out[i, j] = r_if - r_jf``, so ``y_ij = y_j + r_ij`` is where AUV i should be
        given AUV j's pose.
    """
    arr = np.asarray(r_f, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 5:
        raise ValueError(f"r_f: expected shape (N, 5), got {arr.shape}")
    return arr[:, None, :] - arr[None, :, :]


class CommunicationGraph:
    """Directed communication graph of the fleet (Section 2.2).

    Parameters
    ----------
    adjacency : array_like, shape (N, N)
        ``a_ij >= 0``; ``a_ij > 0`` means AUV i hears AUV j with weight a_ij (usually 1).
        The diagonal must be zero (no self-loops).
    hears_leader : sequence of bool, length N
        Which AUVs receive the virtual leader's reference eta_r directly.

    Raises
    ------
    ValueError
        Non-square or mismatched shapes, negative or non-finite weights, self-loops, or an
        AUV that cannot be reached from the virtual leader (docs/decisions.md
        "Communication"); the message names the AUVs, numbered from 1.
    """

    def __init__(self, adjacency: ArrayLike, hears_leader: ArrayLike) -> None:
        adj = np.array(adjacency, dtype=float)
        if adj.ndim != 2 or adj.shape[0] != adj.shape[1] or adj.shape[0] < 1:
            raise ValueError(
                f"topology.adjacency: expected a square N x N matrix, got shape {adj.shape}"
            )
        n = adj.shape[0]
        if not np.all(np.isfinite(adj)) or np.any(adj < 0):
            raise ValueError(
                f"topology.adjacency: expected finite weights >= 0 (0/1), got {adj.tolist()}"
            )
        loops = np.flatnonzero(np.diag(adj))
        if loops.size:
            i = int(loops[0])
            raise ValueError(
                f"topology.adjacency: self-loop at AUV {i + 1} (a[{i}][{i}] = {adj[i, i]:g}); "
                "the diagonal must be 0"
            )
        leader = np.asarray(hears_leader)
        if leader.shape != (n,):
            raise ValueError(
                f"topology.hears_leader: expected {n} values (one per AUV), got shape "
                f"{leader.shape}"
            )
        if not np.all((leader == 0) | (leader == 1)):
            raise ValueError(f"topology.hears_leader: expected booleans, got {leader.tolist()}")
        self._adjacency = adj
        self._adjacency.setflags(write=False)
        self._hears_leader = leader.astype(bool)
        self._hears_leader.setflags(write=False)
        self._neighbours = [np.flatnonzero(adj[i] > 0).tolist() for i in range(n)]
        unreachable = self._unreachable()
        if unreachable:
            raise ValueError(
                "topology: AUV(s) "
                f"{[i + 1 for i in unreachable]} cannot be reached from the virtual leader "
                "(no directed path from an AUV that hears the leader); add edges or set "
                "hears_leader"
            )

    def _unreachable(self) -> list[int]:
        n = self.n
        reached = self._hears_leader.copy()
        queue = deque(int(i) for i in np.flatnonzero(reached))
        # Information flows j -> i when a_ij > 0: follow the columns of the adjacency.
        listeners = [np.flatnonzero(self._adjacency[:, j] > 0) for j in range(n)]
        while queue:
            j = queue.popleft()
            for i in listeners[j]:
                if not reached[i]:
                    reached[i] = True
                    queue.append(int(i))
        return [int(i) for i in np.flatnonzero(~reached)]

    @property
    def n(self) -> int:
        """Number of AUVs N."""
        return int(self._adjacency.shape[0])

    @property
    def adjacency(self) -> FloatArray:
        """The adjacency matrix A = [a_ij] (read-only)."""
        return self._adjacency

    @property
    def hears_leader(self) -> BoolArray:
        """Which AUVs hear the virtual leader (read-only)."""
        return self._hears_leader

    def _check_index(self, name: str, i: int) -> int:
        if not 0 <= int(i) < self.n:
            raise ValueError(f"{name}: expected an AUV index in [0, {self.n - 1}], got {i}")
        return int(i)

    def neighbours(self, i: int) -> list[int]:
        """The neighbour set N_i = {j : a_ij > 0} of AUV i (0-based indices)."""
        return list(self._neighbours[self._check_index("i", i)])

    def weight(self, i: int, j: int) -> float:
        """a_ij: how strongly AUV i weighs what it hears from AUV j (0 if it does not)."""
        return float(self._adjacency[self._check_index("i", i), self._check_index("j", j)])

    def __repr__(self) -> str:
        edges = [(i + 1, j + 1) for i in range(self.n) for j in self._neighbours[i]]
        return (
            f"CommunicationGraph(n={self.n}, hears (i, j)={edges}, "
            f"hears_leader={[int(i) + 1 for i in np.flatnonzero(self._hears_leader)]})"
        )


def _leader_mask(n: int, hears_leader: Sequence[bool] | None) -> list[bool]:
    return [True] * n if hears_leader is None else list(hears_leader)


def ring(n: int, hears_leader: Sequence[bool] | None = None) -> CommunicationGraph:
    """Directed ring: AUV i hears AUV i - 1 (AUV 1 hears AUV N); one AUV has no edges.

    ``hears_leader`` defaults to every AUV.
    """
    n_auv = _check_n(n)
    adj = np.zeros((n_auv, n_auv))
    if n_auv > 1:
        idx = np.arange(n_auv)
        adj[idx, (idx - 1) % n_auv] = 1.0
    return CommunicationGraph(adj, _leader_mask(n_auv, hears_leader))


def complete(n: int, hears_leader: Sequence[bool] | None = None) -> CommunicationGraph:
    """Every AUV hears every other AUV; ``hears_leader`` defaults to every AUV."""
    n_auv = _check_n(n)
    adj = np.ones((n_auv, n_auv)) - np.eye(n_auv)
    return CommunicationGraph(adj, _leader_mask(n_auv, hears_leader))


def nearest_k(
    r_f: ArrayLike, k: int, hears_leader: Sequence[bool] | None = None
) -> CommunicationGraph:
    """Each AUV hears the k AUVs whose formation slots are nearest to its own.

    Distances are between the positions of the offsets r_if; ties go to the lower index.
    ``hears_leader`` defaults to every AUV.
    """
    arr = np.asarray(r_f, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 5:
        raise ValueError(f"r_f: expected shape (N, 5), got {arr.shape}")
    n_auv = arr.shape[0]
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= n_auv - 1:
        raise ValueError(f"k: expected an integer in [1, {n_auv - 1}], got {k!r}")
    pos = arr[:, :3]
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    np.fill_diagonal(dist, np.inf)
    adj = np.zeros((n_auv, n_auv))
    for i in range(n_auv):
        adj[i, np.argsort(dist[i], kind="stable")[:k]] = 1.0
    return CommunicationGraph(adj, _leader_mask(n_auv, hears_leader))


def default_paper_graph() -> CommunicationGraph:
    """The default graph of docs/decisions.md "Communication".

    a_21 = a_32 = a_43 = a_14 = 1 (AUV 2 hears AUV 1, 3 hears 2, 4 hears 3, 1 hears 4),
    strongly connected, and every AUV hears the virtual leader (eq. (30)).
    """
    return ring(4)
