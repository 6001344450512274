"""The plain-text table of ``auvdmpc bench``: one formatter per section of the result.

:func:`format_table` prints the sections of :func:`auvdmpc.experiments.bench.run_bench` one
after the other; a section that did not run is left out, one that was skipped (the cvxpy
reference without the ``reference`` extra) prints its reason in place of its rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: The schemes every section reports, in order.
SCHEMES = ("a", "b", "c")


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f}"


def _header(text: str) -> list[str]:
    return [text, "-" * len(text)]


def format_schemes(result: Mapping[str, Any]) -> list[str]:
    """The closed loop of schemes (a), (b), (c): wall time, buckets, solves, memory."""
    schemes = result["schemes"]
    lines = [
        f"closed loop, paper scenario, {result['options']['duration']:g} s simulated, median of "
        f"{result['options']['repeats']} (load at start {result['load_start']})"
    ]
    lines += _header(
        f"{'scheme':>6} {'wall s':>7} {'RTF':>6} {'RTF cpu':>7} {'ctrl s':>7} "
        f"{'plant+obs s':>11} {'log s':>6} {'solves':>7} {'solve med us':>12} {'p99 us':>7} "
        f"{'peak MB':>8} {'MATLAB s':>8}"
    )
    for scheme in SCHEMES:
        m = schemes[scheme]["median"]
        lines.append(
            f"{scheme:>6} {m['wall_s']:7.3f} {m['real_time_factor']:6.0f} "
            f"{m['real_time_factor_cpu']:7.0f} "
            f"{m['controller_s']:7.3f} {m['plant_observer_s']:11.3f} {m['logging_s']:6.3f} "
            f"{m['solves']:7.0f} {_us(m['solve_median_s']):>12} {_us(m['solve_p99_s']):>7} "
            f"{m['peak_rss_mb']:8.0f} {schemes[scheme]['paper_matlab_s_scaled_to_duration']:8.2f}"
        )
    r = schemes["ratios"]
    lines.append(
        f"controller time (b)/(a) = {r['controller_b_over_a']:.2f}, (c)/(a) = "
        f"{r['controller_c_over_a']:.2f} (paper: {r['paper_b_over_a']:.2f}, "
        f"{r['paper_c_over_a']:.2f})"
    )
    return lines


def format_reference(result: Mapping[str, Any]) -> list[str]:
    """Fast path against DAQP on the whole QP and the cvxpy reference, same recorded states."""
    lines = ["same controllers, same recorded states: fast path, DAQP on the whole QP, cvxpy"]
    lines += _header(
        f"{'scheme':>6} {'periods':>7} {'fast us/period':>14} {'whole us':>9} "
        f"{'cvxpy us/period':>15} {'cvxpy/fast':>10} {'(cpu)':>6} {'|d| whole':>9} "
        f"{'|d| cvxpy':>9}"
    )
    for scheme in SCHEMES:
        ref = result["reference"][scheme]
        whole = max(ref["max_command_difference_to_whole_qp"].values())
        start = (
            f"{scheme:>6} {ref['periods']:7d} {_us(ref['fast_period_s']):>14} "
            f"{_us(ref['whole_qp_period_s']):>9} "
        )
        if "skipped" in ref:
            lines.append(f"{start}{'':>15} {'':>10} {'':>6} {whole:9.1e}  {ref['skipped']}")
            continue
        diff = max(ref["max_command_difference"].values())
        lines.append(
            f"{start}{_us(ref['reference_period_s']):>15} "
            f"{ref['ratio']:10.0f} {ref['ratio_cpu']:6.0f} {whole:9.1e} {diff:9.1e}"
        )
    return lines


def format_floor(result: Mapping[str, Any]) -> list[str]:
    """Controller time per solve against the time inside the QP solver."""
    lines = ["the floor: controller time per solve against the time inside the QP solver"]
    lines += _header(
        f"{'scheme':>6} {'ctrl us':>8} {'solver us':>9} {'ctrl/solver':>11} "
        f"{'reported us':>11} {'ctrl/reported':>13} {'DAQP whole us':>13} "
        f"{'ctrl/whole':>10} {'check/DAQP blocks':>17}"
    )
    for scheme in SCHEMES:
        f = result["floor"][scheme]
        lines.append(
            f"{scheme:>6} {_us(f['controller_per_solve_s']):>8} "
            f"{_us(f['solver_per_solve_s']):>9} {f['controller_over_solver']:11.2f} "
            f"{_us(f['reported_solver_per_solve_s']):>11} "
            f"{f['controller_over_reported']:13.1f} "
            f"{_us(f['whole_qp_daqp_per_solve_s']):>13} "
            f"{f['controller_over_whole_qp_daqp']:10.2f} "
            f"{f['blocks_by_unconstrained_check']:>8d}/{f['blocks_by_daqp']:<8d}"
        )
    return lines


def format_scaling(result: Mapping[str, Any]) -> list[str]:
    """Grid fleets of growing size: controller time per vehicle and its growth."""
    lines = [
        f"scaling: grid formation, collision avoidance on, "
        f"{result['options']['scaling_duration']:g} s simulated"
    ]
    lines += _header(
        f"{'N':>5} {'ctrl us/veh/period':>18} {'growth':>7} {'wall s':>7} {'RTF':>7} "
        f"{'RTF cpu':>7} {'peak MB':>8} {'max CA rows':>11}"
    )
    for row in result["scaling"]["rows"]:
        lines.append(
            f"{row['n_auv']:5d} {_us(row['controller_per_vehicle_period_s']):>18} "
            f"{row['growth']:7.2f} {row['wall_s']:7.3f} {row['real_time_factor']:7.0f} "
            f"{row['real_time_factor_cpu']:7.0f} {row['peak_rss_mb']:8.0f} "
            f"{row['max_ca_rows']:11.0f}"
        )
    return lines


def format_cold_start(result: Mapping[str, Any]) -> list[str]:
    """The first paper run in a fresh process, with the numba cache and without."""
    cold = result["cold_start"]
    lines = [f"cold start: first paper run ({cold['duration_s']:g} s) in a fresh process"]
    lines += _header(
        f"{'cache':>12} {'process s':>9} {'import s':>8} {'build s':>7} {'run s':>6} {'peak MB':>8}"
    )
    for name in ("cached", "empty_cache"):
        if name in cold:
            c = cold[name]
            lines.append(
                f"{name:>12} {c['process_s']:9.2f} {c['import_s']:8.2f} {c['build_s']:7.2f} "
                f"{c['run_s']:6.2f} {c['peak_rss_mb']:8.0f}"
            )
    return lines


def format_targets(result: Mapping[str, Any]) -> list[str]:
    """Every target with what was measured and whether it is met (or why it was skipped)."""
    lines = ["targets"]
    for t in result.get("targets", []):
        if "skipped" in t:
            lines.append(f"  {t['name']:52s} {t['target']:>7} {'—':>9}  {t['skipped']}")
            continue
        met = "met" if t["met"] else "NOT met"
        lines.append(f"  {t['name']:52s} {t['target']:>7} {t['measured']:>9.3g}  {met}")
    return lines


#: (key of the result, formatter) of every optional section, in the order printed.
SECTION_FORMATTERS = (
    ("reference", format_reference),
    ("floor", format_floor),
    ("scaling", format_scaling),
    ("cold_start", format_cold_start),
)


def format_table(result: Mapping[str, Any]) -> str:
    """The benchmark as one plain-text table (sections one after the other)."""
    lines = format_schemes(result)
    for key, formatter in SECTION_FORMATTERS:
        if key in result:
            lines += ["", *formatter(result)]
    lines += ["", *format_targets(result)]
    return "\n".join(lines)
