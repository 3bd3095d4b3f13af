"""The awe-sitl command end to end (run folder, JSON on stdout, progress on stderr)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from awe_core.params import load_params


def awe_sitl(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_plant_demo_writes_a_complete_run_folder(tmp_path):
    out = tmp_path / "demo"
    proc = awe_sitl(
        "run",
        "--mission",
        "plant-demo",
        "--out",
        str(out),
        "--json",
        "--set",
        "plant_demo.duration=8",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert "%" in proc.stderr  # progress went to stderr
    for name in ("params.toml", "log.csv", "plant_demo.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    assert load_params(out / "params.toml").plant_demo.duration == 8
    assert summary["max_hover_speed_mps"] < 1e-3  # open-loop trim holds still in still air
    # the fall takes at least the vacuum time (motor lag, drag) but not much longer
    assert (
        summary["vacuum_fall_time_s"]
        <= summary["fall_time_s"]
        < 1.1 * summary["vacuum_fall_time_s"]
    )
    assert summary["impact_speed_mps"] < math.sqrt(2 * 9.81 * summary["drop_height_m"])
    assert abs(summary["final_height_m"] - 0.3) < 0.01 and summary["final_speed_mps"] < 1e-3
    assert summary["max_tether_force_n"] < 1.0  # slack throughout


def test_steering_json_has_the_documented_keys(tmp_path):
    proc = awe_sitl("steering", "--out", str(tmp_path / "s"), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    for key in ("r_parallel_m", "v_lim_mps", "speeds_mps", "r_top_m", "r_bottom_m"):
        assert key in result
    assert abs(result["r_parallel_m"] - 2 * 11 / (1.225 * 0.21)) < 1e-6
    assert len(result["speeds_mps"]) == len(result["r_top_m"]) == len(result["r_bottom_m"])
    assert (tmp_path / "s" / "steering_radius_vs_speed.png").exists()


def test_summary_table_lists_every_key_aligned():
    from tools.cli import summary_table

    table = summary_table(
        {"landed": True, "touchdown_speed_mps": 0.3217, "failure": None, "slack_m": [2.1, 3.9]}
    )
    lines = table.splitlines()
    assert len(lines) == 4
    assert len({line.index(line.split()[1]) for line in lines}) == 1  # values in one column
    assert "0.322" in table and "-" in lines[2] and "[2.1, 3.9]" in table


def test_summary_table_shows_phases_and_cycles_as_tables():
    from tools.cli import summary_table

    table = summary_table(
        {
            "completed": True,
            "phases": [
                {"name": "TAKEOFF", "start_s": 0.04, "end_s": 9.68},
                {"name": "HOVER_TO_START", "start_s": 9.68, "end_s": 63.0},
                {"name": "LANDED", "start_s": 282.8, "end_s": None},
            ],
            "cycles": [
                {"traction_energy_j": 15684.0, "reentry_energy_j": -1193.04, "efficiency": 0.78},
                {"traction_energy_j": 16456.0, "reentry_energy_j": -688.0, "efficiency": 0.81},
            ],
        }
    )
    lines = table.splitlines()
    assert lines[0].split() == ["completed", "True"]
    # few keys, many records: a row per phase under its keys
    at = lines.index("  phases")
    assert lines[at + 1].split() == ["name", "start_s", "end_s"]
    assert lines[at + 2].split() == ["TAKEOFF", "0.04", "9.68"]
    assert lines[at + 4].split() == ["LANDED", "283", "-"]
    # many keys, few records: a row per key, a column per cycle
    at = lines.index("  cycles")
    assert lines[at + 1].split() == ["1", "2"]
    assert lines[at + 2].split() == ["traction_energy_j", "15684", "16456"]
    assert lines[at + 3].split() == ["reentry_energy_j", "-1193", "-688"]
    assert len({len(line) for line in lines[at + 1 : at + 5]}) == 1  # right-aligned columns


def test_pumping_run_writes_summary_and_plots(tmp_path):
    out = tmp_path / "pumping"
    proc = awe_sitl(
        "run", "--in-process", "--cycles", "1", "--strategy", "rotation", "--out", str(out),
        "--json", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["job"] == "pumping" and summary["strategy"] == "rotation"
    assert len(summary["cycles"]) == 1
    assert "pumping: t =" in proc.stderr and " W" in proc.stderr  # progress with power
    for name in ("pumping.png", "pumping_path.png", "velocity_angle.png", "log.csv", "params.toml"):
        assert (out / name).stat().st_size > 0
    assert 'strategy = "rotation"' in (out / "params.toml").read_text()
    # the paper's calibration targets: rotation has the 7 common ones; one cycle misses two
    assert summary["calibration_targets_met"].endswith(" of 7")
    assert "completed_cycles" in summary["calibration_targets_missed"]


def test_a_plant_that_diverges_ends_the_run_as_failed_with_its_folder_whole(tmp_path, capsys):
    """In-process as in lockstep (where the simulator exits 1): a plant state that leaves the
    finite numbers ends the run, which exits 1 with the reason, its summary, logs and figures
    written, and no traceback."""
    from tools.cli import main

    out = tmp_path / "run"
    argv = ["run", "--in-process", "--set", "wind.speed=1e9", "--out", str(out), "--quiet"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "the mission did not complete: simulation: plant state not finite at t = " in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["incomplete"] is True
    for name in ("log.parquet", "scores.json", "pumping.png"):
        assert (out / name).stat().st_size > 0, name


def test_a_max_time_that_is_not_positive_is_refused_before_a_run_folder(tmp_path, capsys):
    from tools.cli import main

    for value in ("0", "-5", "nan"):
        out = tmp_path / value
        assert main(["run", "--in-process", "--max-time", value, "--out", str(out)]) == 2
        assert f"--max-time: must be > 0 s, got {value}" in capsys.readouterr().err
        assert not out.exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--speed", "2"], "--speed: paces real time; add --realtime"),
        (["--in-process", "--realtime"], "--realtime: paces the stack's processes"),
        (["--in-process", "--speed", "2"], "--speed: paces the stack's processes"),
        (["--mission", "plant-demo", "--realtime"], "the plant demo has none to pace"),
        (["--realtime", "--speed", "0"], "--speed: must be > 0"),
    ],
)
def test_a_pace_without_a_clock_to_pace_is_refused_before_a_run_folder(
    tmp_path, capsys, options, message
):
    """--speed paces real time: without --realtime (lockstep runs as fast as it can) or with
    --in-process (one process, no clock) it would be ignored, so it is refused."""
    from tools.cli import main

    out = tmp_path / "run"
    assert main(["run", *options, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--samples", "-2"], "sweep: --samples: must be >= 0, got -2"),
        (["--samples", "2", "--turbulence", "-0.1"], "--turbulence: must be in [0, 1], got -0.1"),
        (["--turbulence", "0.1"], "for a grid in turbulence use --set wind.turbulence_intensity"),
        (["--scheduler", "nonsense:xx"], "sweep: --scheduler 'nonsense:xx': "),
    ],
)
def test_a_sweep_refuses_bad_options_in_one_line(tmp_path, capsys, options, message):
    from tools.cli import main

    assert main(["sweep", *options, "--out", str(tmp_path / "sweep"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "sweep").exists()  # nothing written for a sweep that did not start


def test_a_sweep_names_the_winds_outside_the_window():
    """Those runs would wait on the pad until --max-time: the sweep says so before they fly."""
    from tools.sweep_command import window_warning

    params = load_params()
    assert window_warning([4.0, 7.0, 13.0], params) is None  # the window's ends are inside
    warning = window_warning([3.0, 7.0, 13.5], params)
    assert warning is not None and warning.startswith("3, 13.5 m/s: outside the operating window")
    assert "4-13 m/s" in warning


def test_params_prints_one_view_at_a_time(capsys):
    from tools.cli import main

    try:
        main(["params", "--markdown", "--mavlink"])
    except SystemExit as exc:  # argparse's usage error
        assert exc.code == 2
    else:
        raise AssertionError("two views accepted")
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.mark.parametrize(
    "command",
    [
        ["run", "--in-process"],
        ["compare"],
        ["sweep"],
        ["steering"],
        ["traction-limit"],
        ["aero-tables"],
        ["plot", "RUN"],
        ["log", "RUN", "--csv"],
    ],
)
def test_an_out_folder_behind_a_file_is_refused_in_one_line(tmp_path, capsys, command):
    """A typo that puts --out inside a file ended in a traceback from mkdir; now one line, exit
    2, before any work."""
    from tools.cli import main

    blocker = tmp_path / "summary.json"
    blocker.write_text("{}")
    argv = [str(tmp_path) if a == "RUN" else a for a in command]
    assert main([*argv, "--out", str(blocker / "x")]) == 2
    err = capsys.readouterr().err
    assert f"--out {blocker / 'x'}: {blocker} is a file, not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_out_folder_that_cannot_be_made_is_refused_in_one_line(tmp_path, capsys):
    """Where the check cannot see it coming (/proc takes no new folders), making the folder
    fails in one line too."""
    from tools.cli import main

    assert main(["steering", "--out", "/proc/awe-sitl-out"]) == 2
    assert "--out /proc/awe-sitl-out: cannot make the folder (" in capsys.readouterr().err
