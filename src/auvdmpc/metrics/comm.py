"""Link metrics of one run from its logged traffic (docs/metrics.md, docs/communication.md).

Read from ``bytes_sent`` and the ``messages_*`` arrays (period, auv) and the attributes
``controller_period`` and ``channel_bit_rate`` (0 for the ideal channel); a run without
them (logged before the link existed) has no link metrics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

#: The per-period counters summed into the metrics.
MESSAGE_ARRAYS = ("messages_sent", "messages_received", "messages_lost", "messages_corrupt")


def comm_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """Fleet bit rate (mean and busiest period), per vehicle, utilisation, message totals.

    ``channel_utilisation`` is the fleet's bits on the wire over the channel's capacity
    (bit rate x simulated time); NaN for the ideal channel (no capacity).
    """
    if "bytes_sent" not in ds:
        return {}
    sent = np.asarray(ds["bytes_sent"].values, dtype=np.float64)
    period = float(ds.attrs["controller_period"])
    n_periods, n_auv = sent.shape
    duration = n_periods * period
    rate = float(ds.attrs.get("channel_bit_rate", 0.0))
    fleet = 8.0 * float(sent.sum()) / duration if duration > 0 else math.nan
    busiest = float(8.0 * sent.sum(axis=1).max() / period) if n_periods else math.nan
    m: dict[str, Any] = {
        "channel_bit_rate_bps": rate,
        "fleet_bit_rate_bps": fleet,
        "fleet_bit_rate_max_period_bps": busiest,
        "bit_rate_per_vehicle_bps": fleet / n_auv,
        "channel_utilisation": fleet / rate if rate > 0 else math.nan,
    }
    for name in MESSAGE_ARRAYS:
        m[name] = int(ds[name].values.sum()) if name in ds else 0
    return m


def comm_summary(m: dict[str, Any]) -> str | None:
    """One line of link metrics for ``auvdmpc run``; None for a run without a link."""
    if "fleet_bit_rate_bps" not in m:
        return None
    rate = m["channel_bit_rate_bps"]
    util = m["channel_utilisation"]
    channel = "ideal channel" if rate <= 0 else f"{rate:g} bit/s channel"
    used = "" if rate <= 0 or not math.isfinite(util) else f", utilisation {util:.1%}"
    return (
        f"link ({channel}): fleet {m['fleet_bit_rate_bps']:.1f} bit/s (busiest period "
        f"{m['fleet_bit_rate_max_period_bps']:.1f}), {m['bit_rate_per_vehicle_bps']:.1f} bit/s "
        f"per vehicle{used}; messages sent {m['messages_sent']}, received "
        f"{m['messages_received']}, lost {m['messages_lost']}, corrupt {m['messages_corrupt']}"
    )


__all__ = ["MESSAGE_ARRAYS", "comm_metrics", "comm_summary"]
