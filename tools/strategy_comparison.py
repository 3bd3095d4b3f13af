"""The comparison of the reentry strategies (paper, "Reentry phase comparison" and its bar
figure): per strategy, the mean power of the traction phases, of the reentries and of the whole
cycles, and the cycle efficiency, from the runs' summaries; the paper's ranking check; the
table and the figure. Pure: summaries in, rows, text and a PNG out (tools.compare_command
flies the runs).

Powers are at the winch [W], > 0 generated. A cycle is traction, reentry and, after a
free-flight reentry, the transition back to taut-tether flight (tools.missions.pumping); the
reentry column counts that transition too, so that traction and reentry make up the cycle:
mean reentry power = (reentry + transition energy) / (reentry + transition time).

The rotors' side: the mean shaft power the rotors take over the cycles, and the net cycle power
(winch less rotors). The paper flies its cycles on the wing alone; where ours need the rotors
(docs/supervisor.md, "Measured missions"), the net power ranks the strategies by what they cost.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: The paper's numbers (7 m/s wind): free flight 908.6 W in traction and 541 W over two cycles;
#: rotation round the ground station "about 0.55" efficiency; climb-and-descend last, positive.
PAPER_TRACTION_W = {"free-flight": 908.6}
PAPER_CYCLE_W = {"free-flight": 541.0}
PAPER_EFFICIENCY = {"free-flight": 541.0 / 908.6, "rotation": 0.55}
#: The paper's ranking by cycle efficiency, best first.
PAPER_RANKING = ("free-flight", "rotation", "climb-descend")

Row = dict[str, Any]


def comparison_row(strategy: str, summary: Mapping[str, Any] | None) -> Row:
    """One strategy's row: completed cycles and the mean powers [W] and efficiency [-] of its
    completed cycles (NaN without one); ``summary`` None: the run gave none (it died)."""
    summary = summary or {}
    cycles = summary.get("cycles") or []
    reentry_e = sum(c["reentry_energy_j"] + c["transition_energy_j"] for c in cycles)
    reentry_t = sum(c["reentry_duration_s"] + c["transition_duration_s"] for c in cycles)
    return {
        "strategy": strategy,
        "completed": bool(summary.get("completed", False)),
        "landed": bool(summary.get("landed", False)),
        "completed_cycles": int(summary.get("completed_cycles") or 0),
        "mean_traction_power_w": as_number(summary.get("mean_traction_power_w")),
        "mean_reentry_power_w": reentry_e / reentry_t if reentry_t > 0 else math.nan,
        "mean_cycle_power_w": as_number(summary.get("mean_cycle_power_w")),
        "cycle_efficiency": as_number(summary.get("cycle_efficiency")),
        "mean_cycle_rotor_power_w": as_number(summary.get("mean_cycle_rotor_power_w")),
        "net_mean_cycle_power_w": as_number(summary.get("net_mean_cycle_power_w")),
        "max_tether_force_n": as_number(summary.get("max_tether_force_n")),
        "touchdown_speed_mps": as_number(summary.get("touchdown_speed_mps")),
        "failure": summary.get("failure") or summary.get("abort_reason"),
    }


def as_number(v: Any) -> float:
    """``v`` as a float if it is a number (not a bool), else NaN (a summary's null or absent key)."""
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def ranking(rows: Sequence[Row], key: str = "cycle_efficiency") -> list[str]:
    """The strategies by ``key`` of their rows (cycle efficiency), best first (those without a
    cycle left out)."""
    flown = [r for r in rows if math.isfinite(r[key])]
    return [r["strategy"] for r in sorted(flown, key=lambda r: -r[key])]


def ranking_verdict(rows: Sequence[Row]) -> tuple[bool | None, str]:
    """Whether the efficiencies rank as in the paper (free flight > rotation > climb-and-descend
    > 0), and a sentence saying so; None when not all three strategies flew a cycle."""
    order = ranking(rows)
    if sorted(order) != sorted(PAPER_RANKING):
        compared = {r["strategy"] for r in rows}
        why = [f"{s} not compared" for s in PAPER_RANKING if s not in compared]
        why += [f"no completed cycle of {s}" for s in PAPER_RANKING if s in compared - set(order)]
        return None, "no ranking: " + ", ".join(why)
    efficiency = {r["strategy"]: r["cycle_efficiency"] for r in rows}
    text = " > ".join(f"{s} {efficiency[s]:.2f}" for s in order)
    ok = tuple(order) == PAPER_RANKING and efficiency[order[-1]] > 0.0
    return ok, ("as in the paper: " if ok else "not as in the paper (free flight > rotation > "
                "climb-descend > 0): ") + text  # fmt: skip


def net_ranking(rows: Sequence[Row]) -> str:
    """The strategies by net cycle power (winch less rotor shaft power), best first, as a
    sentence ('' when none has it)."""
    net = {r["strategy"]: r["net_mean_cycle_power_w"] for r in rows}
    return " > ".join(f"{s} {net[s]:.0f} W" for s in ranking(rows, "net_mean_cycle_power_w"))


def rotor_law_note(zero_thrust_pitch: float, zero_torque_pitch: float) -> str:
    """Which propeller law the rotors' shaft power comes from (propellers.zero_thrust_pitch,
    zero_torque_pitch [m]), as a sentence for the comparison."""
    if zero_thrust_pitch <= 0.0:
        return (
            "The rotors follow the paper's b w^2 and c w^2 at any airspeed, which understates what "
            'their push costs (docs/model.md, "Rotors in axial inflow").'
        )
    torque = (
        f"the torque at {zero_torque_pitch:g} m"
        if zero_torque_pitch > 0.0
        else "the torque constant"
    )
    return (
        f"The rotors' thrust falls with the axial inflow to zero at {zero_thrust_pitch:g} m per "
        f"revolution, {torque} (docs/model.md)."
    )


def comparison_markdown(rows: Sequence[Row], wind_speed: float, rotor_law: str = "") -> str:
    """The comparison table (Markdown), the paper's numbers beside ours, and the verdict;
    ``rotor_law`` (:func:`rotor_law_note`) says where the rotors' column comes from."""

    def w(v: float) -> str:
        return "-" if not math.isfinite(v) else f"{v:.0f}"

    def e(v: float) -> str:
        return "-" if not math.isfinite(v) else f"{v:.2f}"

    lines = [
        f"# Reentry strategies compared ({wind_speed:g} m/s wind)",
        "",
        "Mean powers at the winch [W], > 0 generated; the reentry includes the transition back to "
        "taut-tether flight. Rotors: their mean shaft power over the cycles; net: cycle less "
        "rotors. Paper: its numbers where it gives them." + (f" {rotor_law}" if rotor_law else ""),
        "",
        "| strategy | cycles | landed | traction | reentry | cycle | efficiency | rotors | net "
        "| paper traction | paper cycle | paper efficiency |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["strategy"]
        lines.append(
            f"| {s} | {r['completed_cycles']} | {'yes' if r['landed'] else 'no'} "
            f"| {w(r['mean_traction_power_w'])} | {w(r['mean_reentry_power_w'])} "
            f"| {w(r['mean_cycle_power_w'])} | {e(r['cycle_efficiency'])} "
            f"| {w(r['mean_cycle_rotor_power_w'])} | {w(r['net_mean_cycle_power_w'])} "
            f"| {w(PAPER_TRACTION_W.get(s, math.nan))} | {w(PAPER_CYCLE_W.get(s, math.nan))} "
            f"| {e(PAPER_EFFICIENCY.get(s, math.nan))} |"
        )
    failed = [r for r in rows if not r["completed"]]
    lines += ["", f"Ranking by cycle efficiency: {ranking_verdict(rows)[1]}."]
    if net := net_ranking(rows):
        lines += ["", f"By net cycle power, the rotors counted: {net}."]
    for r in failed:
        lines.append(f"- {r['strategy']}: not completed ({r['failure'] or 'no summary'})")
    return "\n".join(lines) + "\n"


def plot_comparison(rows: Sequence[Row], path: Path, wind_speed: float) -> Path:
    """The paper's bar figure: left, mean traction, reentry and cycle power per strategy, and the
    net cycle power (rotors counted, hatched); right, the cycle efficiency. The paper's values,
    where it gives them, as black outlines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.5))
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    names = [r["strategy"] for r in rows]
    x = range(len(rows))
    kinds = (
        ("mean_traction_power_w", "traction", PAPER_TRACTION_W),
        ("mean_reentry_power_w", "reentry", {}),
        ("mean_cycle_power_w", "cycle", PAPER_CYCLE_W),
        ("net_mean_cycle_power_w", "net of the rotors", {}),
    )
    width = 0.2
    for k, (key, label, paper) in enumerate(kinds):
        offsets = [i + (k - 1.5) * width for i in x]
        hatch = "//" if key.startswith("net") else None
        values = [_zero_nan(r[key]) for r in rows]
        bars = left.bar(offsets, values, width, label=label, hatch=hatch)
        left.bar_label(bars, fmt="%.0f", fontsize=8)
        for i, r in enumerate(rows):
            if r["strategy"] in paper:
                left.bar(
                    offsets[i], paper[r["strategy"]], width, fill=False, edgecolor="k",
                    linestyle="--", label="paper" if k == 0 else None,
                )  # fmt: skip
    left.axhline(0.0, color="k", lw=0.8)
    left.set_xticks(list(x), names)
    left.set_ylabel("mean power [W] (at the winch; net: less the rotors)")
    left.set_title(f"Mean powers ({wind_speed:g} m/s wind)")
    left.legend()
    left.grid(True, axis="y", alpha=0.3)
    bars = right.bar(
        list(x), [_zero_nan(r["cycle_efficiency"]) for r in rows], 0.5, color="tab:purple"
    )
    right.bar_label(bars, fmt="%.2f", fontsize=8)
    for i, r in enumerate(rows):
        if r["strategy"] in PAPER_EFFICIENCY:
            right.bar(
                i, PAPER_EFFICIENCY[r["strategy"]], 0.5, fill=False, edgecolor="k",
                linestyle="--",
            )  # fmt: skip
        if not r["completed"]:
            right.annotate("not completed", (i, 0.02), ha="center", rotation=90, color="tab:red")
    right.set_xticks(list(x), names)
    right.set_ylabel("cycle efficiency (cycle / traction power)")
    right.set_title("Cycle efficiency (dashed: paper)")
    right.set_ylim(bottom=min(0.0, *(_zero_nan(r["cycle_efficiency"]) for r in rows)))
    right.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def _zero_nan(v: float) -> float:
    """Bars cannot draw NaN: a strategy without a cycle gets none."""
    return v if math.isfinite(v) else 0.0
