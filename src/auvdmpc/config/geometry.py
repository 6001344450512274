"""Geometry checks of a scenario: the closest pair of points, the default ring graph and
how densely random initial positions may be packed."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

#: Largest packing density (N sphere volumes of diameter min_separation over the range box
#: grown by min_separation) accepted for random initial positions. Measured with random
#: sequential placement (the redraw rule of docs/decisions.md 'Simulation', d = 4 m, boxes from
#: 8 m to 100 m, flat ones included): placement jams at densities 0.23-0.35; at 0.15 every
#: box filled within 12 draws per AUV, at 0.2 small boxes needed thousands.
MAX_PLACEMENT_DENSITY = 0.15


def closest_pair(points: np.ndarray) -> tuple[int, int, float] | None:
    """The two closest of ``points`` (rows) as (i, j, distance) with i < j, or None if < 2.

    A k-d tree keeps it O(N log N), so large fleets are checked quickly.
    """
    if points.shape[0] < 2:
        return None
    distances, indices = cKDTree(points).query(points, k=2)
    # With coincident points the nearest "other" may be listed first: take the one != i.
    i = int(np.argmin(distances[:, 1]))
    j = int(indices[i, 1]) if int(indices[i, 1]) != i else int(indices[i, 0])
    return min(i, j), max(i, j), float(distances[i, 1])


def ring_adjacency(n_auv: int) -> tuple[tuple[int, ...], ...]:
    """Default graph: AUV i hears AUV i-1 (AUV 1 hears AUV N), docs/decisions.md 'Communication'.

    For N = 4 this is the paper's a_21 = a_32 = a_43 = a_14 = 1. A single AUV has no
    neighbour. Rows are listeners: ``adjacency[i][j] = 1`` when AUV i+1 hears AUV j+1.
    """
    if n_auv < 1:
        raise ValueError(f"n_auv: expected an integer >= 1, got {n_auv}")
    zeros = (0,) * n_auv
    if n_auv == 1:
        return (zeros,)
    rows = []
    for i in range(n_auv):
        row = list(zeros)
        row[(i - 1) % n_auv] = 1
        rows.append(tuple(row))
    return tuple(rows)


def placement_density(
    n_auv: int,
    min_separation: float,
    x: tuple[float, float],
    y: tuple[float, float],
    z: tuple[float, float],
) -> float:
    """N sphere volumes of diameter ``min_separation`` over the range box grown by it."""
    d = min_separation
    box = math.prod(hi - lo + d for lo, hi in (x, y, z))
    return n_auv * math.pi / 6 * d**3 / box
