"""What crosses between vehicles: plan messages, the communication graph and proximity.

PAPER_NOTES "Communication": each AUV broadcasts its predicted output sequence from its
last solve; at period k a vehicle uses its neighbours' sequences from period k-1, shifted
by one sample and padded with the last sample (Jacobi, one exchange per period).

Two channels are modelled:

* the **communication graph** (eq. (30)'s neighbour terms): AUV i receives the plans of the
  AUVs j with a_ij > 0;
* the **proximity channel** used by collision avoidance (eqs. (26)-(28)): every vehicle
  whose plan may come within r_d of this one is heard (plans are exchanged anyway,
  PAPER_NOTES "Outer loop"). Candidates are found with a k-d tree over the plans'
  bounding spheres, so the search is O(N log N), not O(N^2).

Faults (loss, delay, links down) are applied here, never inside a controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Message:
    """One broadcast plan.

    Attributes
    ----------
    sender
        0-based index of the sending AUV.
    stamp
        Controller period k at which the plan was computed.
    y_plan
        Predicted outputs y(k+l|k), l = 1..Np, shape (Np, 5) (eq. (23)); read-only.
    """

    sender: int
    stamp: int
    y_plan: FloatArray


def shift_plan(y_plan: FloatArray, steps: int) -> FloatArray:
    """Shift a plan forward by ``steps`` samples, padding with its last sample.

    A plan computed at period s holds y(s+1..s+Np); at period k = s + steps the receiver
    needs y(k+1..k+Np) (PAPER_NOTES "Communication").
    """
    if steps < 0:
        raise ValueError(f"steps: expected >= 0, got {steps}")
    n = y_plan.shape[0]
    if steps == 0:
        return y_plan.copy()
    out = np.empty_like(y_plan)
    keep = max(n - steps, 0)
    out[:keep] = y_plan[steps:]
    out[keep:] = y_plan[-1]
    return out


class PlanExchange:
    """Mailboxes of the fleet: the latest plan of every AUV, and who may hear whom.

    Parameters
    ----------
    n_auv
        Number of vehicles.
    adjacency
        (N, N) weights, ``adjacency[i, j] > 0`` if AUV i hears AUV j.
    """

    def __init__(self, n_auv: int, adjacency: FloatArray) -> None:
        adjacency = np.asarray(adjacency, dtype=float)
        if adjacency.shape != (n_auv, n_auv):
            raise ValueError(f"adjacency: expected shape ({n_auv}, {n_auv}), got {adjacency.shape}")
        self.n_auv = n_auv
        self.adjacency = adjacency.copy()
        self._neighbours = [np.flatnonzero(adjacency[i] > 0) for i in range(n_auv)]
        self._latest: list[Message | None] = [None] * n_auv

    def post(self, messages: list[Message]) -> None:
        """Deliver this period's broadcasts (they are read from the next period on)."""
        for msg in messages:
            self._latest[msg.sender] = msg

    def latest(self, j: int) -> Message | None:
        """The newest plan received from AUV j, or None before its first broadcast."""
        return self._latest[j]

    def neighbours(self, i: int) -> NDArray[np.intp]:
        """Indices j with a_ij > 0 (the graph neighbours N_i of Section 2.2)."""
        return self._neighbours[i]

    def proximity_candidates(self, radius: float) -> list[NDArray[np.intp]]:
        """For every AUV, the other AUVs whose plans may come within ``radius`` of its own.

        Each plan is bounded by a sphere (centre, radius); two plans can only come within
        ``radius`` if their spheres do, which a k-d tree over the centres finds.
        """
        centres = np.zeros((self.n_auv, 3))
        spans = np.zeros(self.n_auv)
        have = np.zeros(self.n_auv, dtype=bool)
        for j, msg in enumerate(self._latest):
            if msg is None:
                continue
            pos = msg.y_plan[:, :3]
            lo = pos.min(axis=0)
            hi = pos.max(axis=0)
            centres[j] = 0.5 * (lo + hi)
            spans[j] = 0.5 * float(np.linalg.norm(hi - lo))
            have[j] = True
        idx = np.flatnonzero(have)
        out: list[NDArray[np.intp]] = [np.empty(0, dtype=np.intp) for _ in range(self.n_auv)]
        if idx.size < 2:
            return out
        tree = cKDTree(centres[idx])
        reach = radius + 2.0 * float(spans[idx].max())
        pairs = tree.query_pairs(reach, output_type="ndarray")
        if pairs.size == 0:
            return out
        a = idx[pairs[:, 0]]
        b = idx[pairs[:, 1]]
        gap = np.linalg.norm(centres[a] - centres[b], axis=1) - spans[a] - spans[b]
        keep = gap < radius
        a = a[keep]
        b = b[keep]
        both = np.concatenate([a, b])
        other = np.concatenate([b, a])
        order = np.argsort(both, kind="stable")
        both = both[order]
        other = other[order]
        bounds = np.searchsorted(both, np.arange(self.n_auv + 1))
        for i in range(self.n_auv):
            out[i] = other[bounds[i] : bounds[i + 1]]
        return out
