"""``awe-sitl compare``: the comparison's rows, ranking, table and figure on hand-made summaries,
and the command end to end (two strategies, one cycle each, flown by child processes)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from awe_core.params import load_params
from tools.strategy_comparison import (
    comparison_markdown,
    comparison_row,
    net_ranking,
    plot_comparison,
    ranking,
    ranking_verdict,
    rotor_law_note,
)


def _cycle(traction_j, traction_s, reentry_j, reentry_s, transition_j=0.0, transition_s=0.0):
    return {
        "traction_energy_j": traction_j,
        "traction_duration_s": traction_s,
        "reentry_energy_j": reentry_j,
        "reentry_duration_s": reentry_s,
        "transition_energy_j": transition_j,
        "transition_duration_s": transition_s,
    }


def _summary(efficiency: float, cycles=None) -> dict:
    return {
        "completed": True,
        "landed": True,
        "completed_cycles": 2,
        "cycles": cycles or [_cycle(1000.0, 10.0, -100.0, 5.0)],
        "mean_traction_power_w": 100.0,
        "mean_cycle_power_w": 100.0 * efficiency,
        "cycle_efficiency": efficiency,
        "mean_cycle_rotor_power_w": 250.0,
        "net_mean_cycle_power_w": 100.0 * efficiency - 250.0,
        "max_tether_force_n": 300.0,
        "touchdown_speed_mps": 0.3,
    }


def test_the_reentry_power_is_the_reentry_and_transition_energy_over_their_time():
    cycles = [_cycle(9000.0, 60.0, -600.0, 10.0, 300.0, 3.0), _cycle(9000.0, 60.0, -1200.0, 9.0)]
    row = comparison_row("free-flight", _summary(0.7, cycles))
    # (-600 + 300 - 1200) J over (10 + 3 + 9) s
    assert row["mean_reentry_power_w"] == pytest.approx(-1500.0 / 22.0)
    assert row["mean_traction_power_w"] == 100.0 and row["cycle_efficiency"] == 0.7
    assert row["completed"] and row["completed_cycles"] == 2


def test_a_run_without_summary_or_cycles_is_a_row_of_nans_not_completed():
    for summary in (None, {"completed": False, "failure": "RuntimeError: boom", "cycles": []}):
        row = comparison_row("rotation", summary)
        assert not row["completed"] and row["completed_cycles"] == 0
        assert math.isnan(row["mean_reentry_power_w"]) and math.isnan(row["cycle_efficiency"])
    assert comparison_row("rotation", {"failure": "RuntimeError: boom"})["failure"] == (
        "RuntimeError: boom"
    )


def test_the_ranking_is_checked_against_the_papers():
    def rows(ff, rot, cd):
        return [
            comparison_row(s, _summary(e))
            for s, e in (("free-flight", ff), ("rotation", rot), ("climb-descend", cd))
        ]

    ok, text = ranking_verdict(rows(0.7, 0.55, 0.3))
    assert ok is True and text.startswith("as in the paper")
    assert ranking(rows(0.79, 0.37, 0.52)) == ["free-flight", "climb-descend", "rotation"]
    ok, text = ranking_verdict(rows(0.79, 0.37, 0.52))
    assert ok is False and "climb-descend 0.52 > rotation 0.37" in text
    assert ranking_verdict(rows(0.7, 0.5, -0.1))[0] is False  # the last must still be positive
    partial = [*rows(0.7, 0.55, 0.3)[:2], comparison_row("climb-descend", None)]
    ok, text = ranking_verdict(partial)
    assert ok is None and text == "no ranking: no completed cycle of climb-descend"
    ok, text = ranking_verdict(partial[:2])
    assert ok is None and text == "no ranking: climb-descend not compared"
    # the net ranking: winch less rotors, best first (0.7 - 2.5 > 0.55 - 2.5 > 0.3 - 2.5 [x100 W])
    assert net_ranking(rows(0.3, 0.7, 0.55)) == (
        "rotation -180 W > climb-descend -195 W > free-flight -220 W"
    )
    assert net_ranking(partial[2:]) == ""


def test_the_table_and_the_figure(tmp_path):
    rows = [comparison_row("free-flight", _summary(0.8)), comparison_row("rotation", None)]
    table = comparison_markdown(rows, 7.0)
    lines = table.splitlines()
    ff = next(line for line in lines if line.startswith("| free-flight"))
    # ours, the rotors' shaft power and the net, then the paper's
    assert "| 2 | yes | 100 | -20 | 80 | 0.80 | 250 | -170 | 909 | 541 | 0.60 |" in ff
    assert any(line.startswith("| rotation | 0 | no | - |") for line in lines)
    assert "rotation: not completed (no summary)" in table
    assert "By net cycle power, the rotors counted: free-flight -170 W." in table
    # where the rotors' column comes from
    assert "paper's b w^2" not in table
    assert "paper's b w^2" in comparison_markdown(rows, 7.0, rotor_law_note(0.0, 0.0))
    inflow = comparison_markdown(rows, 7.0, rotor_law_note(0.3, 0.6))
    assert "to zero at 0.3 m per revolution, the torque at 0.6 m" in inflow
    assert "to zero at 0.34 m per revolution, the torque constant" in rotor_law_note(0.34, 0.0)
    path = plot_comparison(rows, tmp_path / "c.png", 7.0)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@contextlib.contextmanager
def _compare(*args: str, cwd) -> Iterator[subprocess.Popen]:
    """``awe-sitl compare`` in its own session; its group is killed if a check fails first."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "compare", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        start_new_session=True,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_compare_flies_each_strategy_in_the_same_conditions(tmp_path):
    out = tmp_path / "cmp"
    with _compare(
        "--strategy", "rotation,free-flight", "--cycles", "1", "--set", "wind.speed=7.5",
        "--workers", "1", "--out", str(out), "--json", cwd=tmp_path,
    ) as proc:  # fmt: skip
        stdout, stderr = proc.communicate(timeout=300)
    # one at a time (the other xdist worker may fly a real-time stack); one cycle each: no
    # efficiency ranking of three, but every strategy completed
    assert proc.returncode == 0, stderr
    result = json.loads(stdout)
    assert [r["strategy"] for r in result["rows"]] == ["rotation", "free-flight"]
    assert result["ranking_as_paper"] is None and result["wind_speed_m_s"] == 7.5
    assert "rotation: flying" in stderr and "free-flight: done, 1 cycles" in stderr
    for row in result["rows"]:
        s = row["strategy"]
        summary = json.loads((out / s / "summary.json").read_text())
        assert result["summaries"][s] == summary
        assert summary["strategy"] == s and summary["completed_cycles"] == 1
        assert row["mean_traction_power_w"] == summary["mean_traction_power_w"]
        assert row["cycle_efficiency"] == summary["cycle_efficiency"]
        params = load_params(out / s / "params.toml")  # the comparison's tree, its strategy
        assert params.wind.speed == 7.5 and params.supervisor.cycles == 1
        assert params.supervisor.strategy == s
        assert (out / s / "pumping.png").stat().st_size > 0
    for name in ("comparison.png", "comparison.md", "comparison.json", "params.toml"):
        assert (out / name).stat().st_size > 0
    # the sky views, one 460 px panel per flown strategy (a PNG's width: bytes 16-20)
    png = (out / "reentry_paths.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">I", png[16:20])[0] == 2 * 460
    calibration = json.loads((out / "calibration.json").read_text())
    assert [r["strategy"] for r in calibration["runs"]] == ["rotation", "free-flight"]
    assert result["calibration"] == {
        r["strategy"]: {"met": r["met"], "applicable": r["applicable"]} for r in calibration["runs"]
    }
    assert result["calibration"]["rotation"]["applicable"] == 7  # the paper's traction and
    assert result["calibration"]["free-flight"]["applicable"] == 15  # cycle targets: free flight


def test_ctrl_c_stops_the_strategies_in_flight(tmp_path):
    out = tmp_path / "cmp"
    with _compare("--out", str(out), "--workers", "2", cwd=tmp_path) as proc:
        logs = [out / "logs" / f"{s}.log" for s in ("free-flight", "rotation")]
        deadline = time.monotonic() + 60
        while not all(p.exists() and "pumping: t =" in p.read_text() for p in logs):
            assert time.monotonic() < deadline and proc.poll() is None, "no flight started"
            time.sleep(0.2)
        children = _children_flying(out)
        assert len(children) == 2
        os.kill(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=15)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not _children_flying(out)  # stopped and reaped: their pids are gone
    assert not (out / "climb-descend").exists()  # the third never started


def _children_flying(out) -> list[int]:
    """Pids of the processes whose command line flies into ``out`` (our own children)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"--in-process" in cmdline and str(out / "params.toml").encode() in cmdline:
            pids.append(int(entry))
    return pids


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("compare", "--strategy", "glide"), "compare: 'glide': not a strategy"),
        (("compare", "--strategy", "all,rotation"), "compare: 'all,rotation': 'all' stands alone"),
        (("compare", "--workers", "0"), "compare: --workers must be >= 1"),
        (("sweep", "--workers", "0"), "sweep: --workers: must be >= 1, got 0"),
    ],
)
def test_bad_options_end_with_one_line_and_status_2(tmp_path, args, message):
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", *args, "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=60,
    )
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()  # no traceback
    assert line.startswith(f"awe-sitl: error: {message}")
    assert not (tmp_path / "x").exists()  # nothing written for a command that did not start


def test_a_wind_outside_the_window_is_named_at_once(tmp_path):
    """As `run` does: the strategies would wait on the pad until --max-time, so compare says so
    before they fly (here they give up after 1 simulated second)."""
    out = tmp_path / "cmp"
    with _compare(
        "--strategy", "free-flight", "--wind", "14", "--max-time", "1", "--workers", "1",
        "--out", str(out), cwd=tmp_path,
    ) as proc:  # fmt: skip
        _, stderr = proc.communicate(timeout=120)
    lines = stderr.splitlines()
    warning = next(i for i, line in enumerate(lines) if "warning: the wind, 14 m/s" in line)
    assert "above the operating window 4-13 m/s" in lines[warning]
    assert warning < next(i for i, line in enumerate(lines) if "free-flight: " in line)
