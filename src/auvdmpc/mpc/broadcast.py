"""The broadcast commitment of an acoustic link: the box a sender keeps its plans in until
its next broadcast, its hard rows, and what a receiver knows from it.

docs/safety.md "Broadcast commitment" derives every quantity here. On a TDMA link every
held plan is seconds old, so a sender keeps each new plan within a box around its last
broadcast *as the receivers decode it* (:class:`Broadcast`, :func:`broadcast_rows`), and a
receiver bounds the sender's current plan by the chain of boxes since the broadcast it
holds (:func:`broadcast_rho`), whatever the plan's age.

Layer 1: numpy, numba and the safety layer's radii only (docs/architecture.md).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

if TYPE_CHECKING:
    from auvdmpc.mpc.safety import UncertaintyModel

FloatArray = NDArray[np.float64]

#: First lead the broadcast commitment binds: lead 1 starts at the measured pose (the
#: re-anchoring), so it is left to the one-period bound rho(1, 1) of the receivers.
BROADCAST_FIRST_LEAD = 2


#: Distinct box shapes kept by :func:`broadcast_widths` and :func:`box_widths`: a fleet
#: has one (delta, growth, flat) and at most a TDMA cycle of holds.
_WIDTH_CACHE_SIZE = 1024


@functools.lru_cache(maxsize=_WIDTH_CACHE_SIZE)
def broadcast_widths(
    delta: float, growth: float, n: int, flat: int = BROADCAST_FIRST_LEAD
) -> FloatArray:
    """W(l), l = 1..n: the box half-width per axis at lead l of a plan when it is broadcast,
    ``delta`` up to lead ``flat`` and ``growth`` more per lead after it (a funnel).

    Read-only and shared: every vehicle and period asks for the same few shapes, and
    computing them again took about 5 % of an acoustic example's loop (BENCHMARKS.md
    "Acoustic link: the box widths computed once")."""
    leads = np.arange(1, n + 1)
    widths = delta + growth * np.maximum(leads - flat, 0)
    widths.flags.writeable = False
    return widths


class Broadcast(NamedTuple):
    """The broadcast commitment a vehicle keeps this period (docs/safety.md)."""

    reference: FloatArray
    """(Np, >= 3): its last broadcast plan, as decoded, shifted to k+1..k+Np by the
    receivers' rule (past its end: the stale extrapolation)."""
    delta: float
    """delta_B: half-width per axis of the box at the first leads [m]."""
    growth: float
    """g: how much wider the box is per lead after them [m]."""
    hold: int = 0
    """Periods until the plan that will be broadcast next (0: this period's): the box of
    lead l is ``W(max(l - hold, 2))``, the width that sample has when that plan is sent, so
    every sample keeps one box from period to period until then (:func:`box_widths`)."""
    reserve: float = 0.0
    """m: the QP keeps the box this much narrower (:func:`broadcast_rows`), so that the
    previous plan replayed from a pose re-anchored by up to ``reserve`` still keeps it."""
    flat: int = BROADCAST_FIRST_LEAD
    """Leads up to which the funnel is ``delta`` wide (:func:`broadcast_widths`)."""


def box_widths(commitment: Broadcast, n: int) -> FloatArray:
    """The half-widths per axis at leads 1..n of the box ``commitment`` is kept in (A5):
    ``W(max(l - hold, BROADCAST_FIRST_LEAD))`` of :func:`broadcast_widths`. A sample's box
    is the same every period until the next broadcast (the hold shrinks as the lead
    does), so the previous plan, shifted, keeps it up to its re-anchoring: the box is
    recursively feasible, unlike a funnel that narrows every period (docs/safety.md
    "Broadcast commitment"). Read-only and shared, as :func:`broadcast_widths`."""
    return _box_widths(commitment.delta, commitment.growth, commitment.flat, commitment.hold, n)


@functools.lru_cache(maxsize=_WIDTH_CACHE_SIZE)
def _box_widths(delta: float, growth: float, flat: int, hold: int, n: int) -> FloatArray:
    W = broadcast_widths(delta, growth, n, flat)
    leads = np.maximum(np.arange(1, n + 1) - max(hold, 0), BROADCAST_FIRST_LEAD)
    widths = W[np.minimum(leads, n) - 1]
    widths.flags.writeable = False
    return widths


def broadcast_rho(
    model: UncertaintyModel,
    width: float,
    link_ages: Sequence[int],
    delta: float,
    growth: float,
    in_box: bool = True,
    flat: int = BROADCAST_FIRST_LEAD,
) -> float:
    """rho_B: how far the sender's current plan may be from the held broadcast at the leads
    of the guarantee rows (<= G + 1), whatever its age (docs/safety.md "Broadcast commitment").

    ``width`` [m, norm] bounds the sender's current plan there against the held broadcast
    shifted by the receivers' rule (``sqrt(3) W(G + 1)`` of the box rows of
    :func:`broadcast_rows`; the threshold for an event trigger on a lossless channel).
    Every broadcast the receiver may not hold adds a link: that broadcast, of age a_n, kept
    the box of the one before it at its lead a_n + G + 1, ``sqrt(3) W``, and past its Np
    samples (an extrapolation of both) the two part at most at the relative speed 2 V.
    ``in_box``: the current plan keeps the box from lead :data:`BROADCAST_FIRST_LEAD` on;
    its lead 1 is within ``rho(1, 1)`` of the previous plan's lead 2 (one period of the age
    model). Else (an event trigger: the current plan may be a new broadcast) every lead
    up to G + 1 is within ``rho(1, G + 1)`` of the previous plan.
    """
    lead = model.params.guarantee_leads + 1
    Np = model.horizon
    W = broadcast_widths(delta, growth, Np, flat)
    past = 2.0 * model.chord  # 2 V Ts per sample past a link's end
    links = sum(
        math.sqrt(3.0) * float(W[min(a + lead, Np) - 1]) + past * max(0, a + lead - Np)
        for a in link_ages
    )
    return width + links + model.plan_radius(1, 1 if in_box else lead)


def broadcast_rows(
    gamma: FloatArray, free: FloatArray, commitment: Broadcast, extra: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The broadcast commitment as hard rows ``lower <= C z <= upper`` (docs/safety.md).

    The new plan's position at lead l = :data:`BROADCAST_FIRST_LEAD`..Np,
    ``free[l-1] + gamma[l-1] z``, stays within the box width (:func:`box_widths`) less the
    reserve (plus ``extra[l-1]`` [m], when given: a recovery into a box that was left) per
    axis of the reference's sample l. Rows are ordered by sample, then x, y, z.
    """
    Np, _, n_z = gamma.shape
    first = BROADCAST_FIRST_LEAD - 1
    C = gamma[first:, :3, :].reshape(3 * (Np - first), n_z)
    target = (commitment.reference[first:, :3] - free[first:, :3]).ravel()
    kept = np.maximum(box_widths(commitment, Np)[first:] - commitment.reserve, 0.0)
    if extra is not None:
        kept = kept + extra[first:]
    width = np.repeat(kept, 3)
    return np.ascontiguousarray(C), target - width, target + width


@njit(cache=True)
def _breach(y_plan: FloatArray, reference: FloatArray, widths: FloatArray) -> float:
    worst = 0.0
    for l in range(BROADCAST_FIRST_LEAD - 1, y_plan.shape[0]):
        for c in range(3):
            worst = max(worst, abs(y_plan[l, c] - reference[l, c]) - widths[l])
    return worst


def broadcast_breach(y_plan: FloatArray, commitment: Broadcast, reserved: bool = False) -> float:
    """Largest excess [m] of ``y_plan`` over the broadcast commitment's box (0: kept; the
    box :func:`box_widths`, narrowed by the reserve when ``reserved``: the QP's box)."""
    widths = box_widths(commitment, y_plan.shape[0])
    if reserved:
        widths = widths - commitment.reserve
    return float(_breach(y_plan, commitment.reference, widths))
