"""`awe-sitl sweep` (issue 7): the plan is reproducible from the seed; the embedded local cluster and
an existing scheduler + worker on loopback give the same table; a worker killed mid-sweep loses
and duplicates no row. Every process started here is stopped by its id."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from awe_core.params import ConfigError, Params
from tests.conftest import make_params
from tests.test_stack import OVERRIDES
from tools.sweep import (
    MONTE_CARLO,
    TRUNCATION,
    apply_overrides,
    drawn_keys,
    parse_values,
    parse_vary,
    plan_runs,
    power_curve,
    report_markdown,
)

REPO = Path(__file__).resolve().parents[1]
SETS = [a for o in OVERRIDES for a in ("--set", o)]


def test_grid_and_values():
    assert parse_values("5:12:1") == [5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0]
    assert parse_values("6,8") == [6.0, 8.0]
    runs = plan_runs(parse_values("5:12:1"), ["free-flight", "rotation", "climb-descend"])
    assert len(runs) == 24 and len({r.run_id for r in runs}) == 24
    assert {(r.strategy, r.wind) for r in runs} == {
        (s, w) for s in ("free-flight", "rotation", "climb-descend") for w in range(5, 13)
    }
    with pytest.raises(ValueError):
        parse_values("5:1:1")


def test_monte_carlo_is_reproducible_and_truncated():
    a = plan_runs([7.0], ["rotation"], samples=40, seed=5)
    b = plan_runs([7.0], ["rotation"], samples=40, seed=5)
    c = plan_runs([7.0], ["rotation"], samples=40, seed=6)
    assert [r.overrides for r in a] == [r.overrides for r in b]
    assert [r.overrides for r in a] != [r.overrides for r in c]
    # a run's draws do not depend on how many runs follow it
    assert [r.overrides for r in plan_runs([7.0], ["rotation"], 10, 5)] == [
        r.overrides for r in a[:10]
    ]
    mass = [r.overrides["plant_errors.mass_scale"] for r in a]
    sigma = MONTE_CARLO["plant_errors.mass_scale"].sigma
    assert max(abs(m - 1.0) for m in mass) <= TRUNCATION * sigma
    assert len(set(mass)) == 40
    wind = [r.overrides["wind.speed"] for r in a]
    assert max(abs(w - 7.0) for w in wind) <= TRUNCATION * MONTE_CARLO["wind.speed"].sigma
    params = apply_overrides(Params(), a[0].overrides)  # a valid tree
    assert params.plant_errors.mass_scale == mass[0]
    assert params.wind.turbulence_seed == a[0].overrides["wind.turbulence_seed"]


def test_a_varied_parameter_is_one_more_axis_of_the_grid():
    varied = [("tethered.target_elevation", [0.45, 0.55]), ("supervisor.cycles", [1, 2])]
    runs = plan_runs([6.0, 8.0], ["free-flight", "rotation"], varied=varied)
    assert len(runs) == 16 and len({r.run_id for r in runs}) == 16
    combos = {
        (r.strategy, r.wind, r.point["tethered.target_elevation"], r.point["supervisor.cycles"])
        for r in runs
    }
    assert len(combos) == 16  # every combination once
    for r in runs:  # the point is what the run flies
        params = apply_overrides(Params(), r.overrides)
        assert params.tethered.target_elevation == r.point["tethered.target_elevation"]
        assert params.supervisor.cycles == r.point["supervisor.cycles"]
        assert params.wind.speed == r.wind and params.supervisor.strategy == r.strategy
    # without --vary the plan is the plain grid's, run ids and Monte Carlo draws alike
    plain = plan_runs([6.0, 8.0], ["rotation"], samples=3, seed=4)
    assert plan_runs([6.0, 8.0], ["rotation"], samples=3, seed=4, varied=()) == plain
    assert all(r.point == {} for r in plain)


def test_the_power_curve_and_report_have_a_line_per_varied_value():
    rows = [
        {"run_id": f"r{i:04d}", "strategy": "free-flight", "wind": w, "wind_speed": w,
         "tethered.target_elevation": e, "mean_cycle_power_w": p, "completed": True,
         "run_folder": f"runs/r{i:04d}"}
        for i, (w, e, p) in enumerate([(7.0, 0.45, 250.0), (7.0, 0.55, 225.0), (10.0, 0.45, 440.0)])
    ]  # fmt: skip
    curve = power_curve(rows, varied=["tethered.target_elevation"])
    assert curve == {
        "free-flight, tethered.target_elevation=0.45": [(7.0, 250.0), (10.0, 440.0)],
        "free-flight, tethered.target_elevation=0.55": [(7.0, 225.0)],
    }
    report = report_markdown(rows, {}, "t", varied=["tethered.target_elevation"])
    assert "| free-flight, tethered.target_elevation=0.55 | 225 | - |" in report
    assert "| r0001 | free-flight, tethered.target_elevation=0.55 | 7.00 | yes |" in report


def test_the_parameters_a_draw_sets_are_the_draws_own():
    """What --vary may not name with --samples: the rotor pitch only with the inflow law on."""
    paper = drawn_keys(Params())
    inflow = drawn_keys(
        make_params("propellers.zero_thrust_pitch=0.3", "propellers.zero_torque_pitch=0.6")
    )
    assert {"plant_errors.lift_scale", "plant_errors.cg_offset", "wind.turbulence_seed"} <= paper
    assert "plant_errors.rotor_pitch_scale" not in paper
    assert inflow - paper == {"plant_errors.rotor_pitch_scale"}


def test_vary_parses_numbers_integers_and_choices_and_refuses_bad_input():
    base = Params()
    assert parse_vary("tethered.target_elevation=0.4:0.55:0.05", base) == (
        "tethered.target_elevation",
        [0.4, 0.45, 0.5, 0.55],
    )
    _, values = parse_vary("supervisor.cycles=1,3", base)
    assert values == [1, 3] and all(type(v) is int for v in values)
    assert parse_vary("tethered.loops=down,up", base) == ("tethered.loops", ["down", "up"])
    bad = {
        "tethered.target_elevation": "expected GROUP.NAME=",
        "wind.speed=5,7": "use --wind",
        "supervisor.strategy=rotation": "use --strategy",
        "tethered.no_such=1": "unknown parameter",
        "no_such.group=1": "unknown parameter",
        "tethered.target_elevation=-1,0.5": "tethered.target_elevation: must be > 0",
        "supervisor.cycles=1.5": "an integer parameter",
        "tethered.loops=down,sideways": "tethered.loops",
        "tethered.target_elevation=0.5,0.5": "listed twice",
        "drone.tether_attachment=1": "only a number or a choice",
    }
    for text, message in bad.items():
        with pytest.raises(ConfigError, match=message):
            parse_vary(text, base)


def sweep_cli(out: Path, *extra: str) -> subprocess.CompletedProcess:
    argv = [
        sys.executable, "-m", "tools.cli", "sweep", "--wind", "6,8", "--strategy", "rotation",
        "--samples", "1", "--seed", "3", "--max-time", "6", "--out", str(out), "--quiet",
        *SETS, *extra,
    ]  # fmt: skip
    return subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=REPO)


@contextlib.contextmanager
def started(argv: list[str], log: Path):
    """A process in its own session, stopped by its pid (then its group) when the block ends."""
    env = dict(os.environ, PYTHONPATH=str(REPO))  # the workers import this checkout's code
    with log.open("w") as f:
        proc = subprocess.Popen(
            argv, stdout=f, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the group we created: the worker's children


def wait_for(path: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not (path.exists() and path.stat().st_size > 0):
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.1)


def test_local_cluster_and_existing_scheduler_give_the_same_table(tmp_path):
    local = sweep_cli(tmp_path / "local")
    assert local.returncode == 0, local.stderr
    file = tmp_path / "scheduler.json"
    with started(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
        tmp_path / "scheduler.log",
    ):  # fmt: skip
        wait_for(file)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with started(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
             "--host", "127.0.0.1", "--no-dashboard"],
            tmp_path / "worker.log",
        ):  # fmt: skip
            remote = sweep_cli(tmp_path / "remote", "--scheduler", address)
    assert remote.returncode == 0, remote.stderr
    a = (tmp_path / "local" / "sweep.csv").read_text()
    b = (tmp_path / "remote" / "sweep.csv").read_text()
    assert a == b
    assert len(a.splitlines()) == 3
    for name in ("sweep.parquet", "power_curve.png", "report.md", "calibration.png"):
        assert (tmp_path / "remote" / name).exists()
    # every run against the paper's targets: 6 s of a mission completes no cycle
    calibration = json.loads((tmp_path / "remote" / "calibration.json").read_text())
    spread = TRUNCATION * MONTE_CARLO["wind.speed"].sigma  # the draws' wind around 6 and 8 m/s
    winds = sorted(r["wind_speed_mps"] for r in calibration["runs"])
    assert winds == pytest.approx([6.0, 8.0], abs=spread)
    for run in calibration["runs"]:
        cycles = next(c for c in run["checks"] if c["name"] == "completed_cycles")
        assert run["strategy"] == "rotation" and cycles["met"] is False
    info = json.loads((tmp_path / "remote" / "sweep.json").read_text())
    assert info["scheduler"] == address and info["runs"] == 2


def test_a_sweep_over_a_varied_parameter_writes_its_column_and_a_line_per_value(tmp_path):
    out = tmp_path / "vary"
    done = sweep_cli(out, "--wind", "6", "--vary", "tethered.target_elevation=0.5,0.55")
    assert done.returncode == 0, done.stderr
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [float(r["tethered.target_elevation"]) for r in rows] == [0.5, 0.55]
    for r in rows:  # each run folder's tree has its value
        flown = (out / r["run_folder"] / "params.toml").read_text()
        assert f"target_elevation = {r['tethered.target_elevation']}" in flown
    info = json.loads((out / "sweep.json").read_text())
    assert info["varied"] == {"tethered.target_elevation": [0.5, 0.55]} and info["runs"] == 2
    bad = sweep_cli(tmp_path / "bad", "--vary", "plant_errors.lift_scale=0.9,1.1")
    assert bad.returncode == 2 and "the Monte Carlo draws it" in bad.stderr
    assert not (tmp_path / "bad").exists()


def kill_scenario(out: str) -> None:
    """Sweep 3 runs on a 2-worker local cluster and SIGKILL a worker busy with a run; print the
    rows and the killed pid as JSON. Run in a subprocess (tests below): the local cluster's
    multiprocessing helpers then end with it."""
    import threading

    from tests.conftest import make_params
    from tools.sweep_command import dask_client, run_sweep

    params = make_params(*OVERRIDES)
    runs = plan_runs([6.0, 7.0, 8.0], ["rotation"], base=params)
    killed: list[int] = []

    def kill_a_busy_worker(client) -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                time.sleep(1.0)  # well into the mission
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.05)

    with dask_client(None, 2) as client:
        killer = threading.Thread(target=kill_a_busy_worker, args=(client,))
        killer.start()
        rows = run_sweep(client, runs, params, Path(out), "pumping", 12.0)
        killer.join()
    print(json.dumps({"killed": killed, "rows": rows}))


def test_a_worker_killed_mid_sweep_loses_and_duplicates_no_row(tmp_path):
    from tests.conftest import make_params
    from tools.sweep_runner import fly_one

    code = f"from tests.test_sweep import kill_scenario; kill_scenario({str(tmp_path / 'sweep')!r})"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=REPO
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.splitlines()[-1])
    assert result["killed"], "no worker was killed"
    rows = result["rows"]
    params = make_params(*OVERRIDES)
    runs = plan_runs([6.0, 7.0, 8.0], ["rotation"], base=params)
    assert [r["run_id"] for r in rows] == [r.run_id for r in runs]
    # every row is a whole flight: the mission reached its time limit
    for r in rows:
        assert r["duration_s"] == pytest.approx(12.0, abs=0.06), r
        assert r["failure"].startswith("not landed after 12 s (HOVER_TO_START, waiting for "), r
    # and the run that died with its worker is the same flight as without Dask
    again = [fly_one(r, params, str(tmp_path / "again"), "pumping", 12.0) for r in runs]
    assert json.dumps(again) == json.dumps(rows)  # NaN-aware: NaN != NaN, "NaN" == "NaN"


def test_monte_carlo_draws_the_rotor_pitches_only_with_the_inflow_law():
    from tests.conftest import make_params
    from tools.sweep import ROTOR_PITCH_ERROR

    inflow = make_params("propellers.zero_thrust_pitch=0.3", "propellers.zero_torque_pitch=0.6")
    paper = plan_runs([7.0], ["free-flight"], samples=30, seed=9, base=Params())
    drawn = plan_runs([7.0], ["free-flight"], samples=30, seed=9, base=inflow)
    assert all("plant_errors.rotor_pitch_scale" not in r.overrides for r in paper)
    scales = [r.overrides.pop("plant_errors.rotor_pitch_scale") for r in drawn]
    # drawn last: every other error is the paper law's draw for the same seed
    assert [r.overrides for r in drawn] == [r.overrides for r in paper]
    assert max(abs(s - 1.0) for s in scales) <= TRUNCATION * ROTOR_PITCH_ERROR.sigma
    assert len(set(scales)) == 30
