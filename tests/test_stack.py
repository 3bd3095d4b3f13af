"""The stack as four processes (issue: the stack as real processes): lockstep gives the in-process
flight, a dead component stops the run within 2 s and is named, and two stacks side by side do not
interfere. Every process started here is stopped by its id (tests/process_guard.py checks that
none is left behind)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from links.ground import PHASE_MODE_TAG, split_custom_mode
from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import create_run_folder
from tools.run_log import read_run_log
from tools.run_tlog import write_tlog
from tools.stack.stack_run import COMPONENTS
from tools.stack.testing import assert_stopped_cleanly
from tools.stack.testing import free_instance as find_free_instance
from tools.stack.testing import stop_launcher as stop

#: A mission that reaches traction within the simulated time (as in test_pumping_wiring).
OVERRIDES = (
    "supervisor.strategy=rotation",
    "supervisor.start_distance=150",
    "supervisor.start_elevation=0.52",
    "tethered.loops=up",
)
MAX_TIME = 45.0


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *args]


def run_args(out: Path, instance: int, max_time: float, *overrides: str) -> list[str]:
    sets = [a for o in overrides for a in ("--set", o)]
    return cli(
        "run", "--mission", "pumping", "--max-time", str(max_time), "--instance", str(instance),
        "--out", str(out), "--quiet", "--json", *sets,
    )  # fmt: skip


def in_process_reference(out: Path, max_time: float, *overrides: str) -> dict:
    params = make_params(*overrides)
    create_run_folder(out, "pumping", params)
    return run_in_process(params, PumpingMission(params, False, max_time), out)


def children(pid: int) -> dict[str, int]:
    """The stack's components started by launcher ``pid``: name -> pid (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and len(argv) > 3 and argv[2] == b"tools.cli":
            found[argv[3].decode()] = int(entry.name)
    return found


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


def test_lockstep_flies_the_in_process_flight(tmp_path):
    """In turbulence, so that the mission log's gust estimate also shows that the supervisor
    process heard the wind before the run, as the in-process loop gives it."""
    instance = find_free_instance()
    overrides = (*OVERRIDES, "wind.turbulence_intensity=0.1")
    ref = in_process_reference(tmp_path / "in-process", MAX_TIME, *overrides)
    out = tmp_path / "lockstep"
    proc = subprocess.run(
        run_args(out, instance, MAX_TIME, *overrides), capture_output=True, text=True, timeout=300
    )
    # the mission ends by its time limit: a summary, and exit 1 (the mission did not complete)
    assert proc.returncode == 1, proc.stderr
    assert "the mission did not complete: not landed after" in proc.stderr
    got = json.loads(proc.stdout)
    assert_stopped_cleanly(out)
    assert got["transport"] == "lockstep" and ref["transport"] == "in-process"
    names = [p["name"] for p in got["phases"]]
    assert "TRACTION" in names
    assert got["phases"] == ref["phases"]
    assert got["cycles"] == ref["cycles"]
    for key in ("max_tether_force_n", "duration_s", "failure"):
        assert got[key] == ref[key]
    # stronger than the 1 % the issue asks: every logged value is the same, bit for bit
    for name in ("plant.csv", "flight.csv", "mission.csv", "log.parquet"):
        assert (out / name).read_bytes() == (tmp_path / "in-process" / name).read_bytes(), name
    assert_the_logs_tlog_is_what_the_link_sent(out)


def tlog_messages(path: Path) -> dict[str, list]:
    """{message type: its messages in order} of a .tlog."""
    log = mavutil.mavlink_connection(str(path), dialect="development")
    found: dict[str, list] = {}
    while (m := log.recv_match()) is not None:
        found.setdefault(m.get_type(), []).append(m)
    return found


def assert_the_logs_tlog_is_what_the_link_sent(run: Path) -> None:
    """The .tlog rebuilt from the run log (tools/run_tlog.py) against the live ground link's
    ground.tlog of the same flight, at the times both sent a message: equal within the link's
    quantisation, the phases and modes the same. (The heading is not compared: the link takes
    it from the estimated velocity, which is ill-defined when the drone stands still.)"""
    params = make_params(*OVERRIDES)
    write_tlog(read_run_log(run), params, True, run / "log.tlog", 0.0)
    rebuilt, live = tlog_messages(run / "log.tlog"), tlog_messages(run / "ground.tlog")
    for kind, fields, tolerance in (
        # the same integers: the link encodes the same position and velocity
        ("GLOBAL_POSITION_INT", ("lat", "lon", "alt", "relative_alt", "vx", "vy", "vz"), 0),
        # the estimate decoded from 1e-7 deg (1.1 cm) and 1 cm/s
        ("LOCAL_POSITION_NED", ("x", "y", "z", "vx", "vy", "vz"), 0.011),
        # float32 fields of angles up to pi
        ("ATTITUDE", ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"), 1e-6),
    ):
        ours = {m.time_boot_ms: m for m in rebuilt[kind]}
        sent = {m.time_boot_ms: m for m in live[kind]}
        common = sorted(set(ours) & set(sent))
        assert len(common) > 50, kind
        for ms in common:
            a, b = ours[ms], sent[ms]
            for f in fields:
                assert getattr(a, f) == pytest.approx(getattr(b, f), abs=tolerance), (kind, ms, f)
    phases = [m.text for m in rebuilt["STATUSTEXT"]]
    assert phases == [m.text for m in live["STATUSTEXT"] if m.text.startswith("Phase ")]

    # the modes shown while the supervisor's phases run (the live link shows Hold before the
    # first phase reaches the vehicle)
    def phase_modes(heartbeats: list) -> list[int]:
        tagged = [
            m.custom_mode
            for m in heartbeats
            if split_custom_mode(m.custom_mode)[2] >= PHASE_MODE_TAG
        ]
        return list(dict.fromkeys(tagged))

    assert len(phase_modes(rebuilt["HEARTBEAT"])) >= 5
    assert phase_modes(rebuilt["HEARTBEAT"]) == phase_modes(live["HEARTBEAT"])


def wait_until_simulating(proc: subprocess.Popen, out: Path) -> None:
    deadline = time.monotonic() + 120
    sim_log = out / "logs" / "sim.log"
    while not (sim_log.exists() and "simulating" in sim_log.read_text()):
        assert time.monotonic() < deadline, "the stack did not come up"
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)


def wait_until_flown(out: Path, seconds: float) -> None:
    """Until the simulator's log holds ``seconds`` of simulated time (it flushes each second):
    on a loaded machine a second of wall time may fly less than that."""
    deadline = time.monotonic() + 120
    plant = out / "plant.csv"
    rows = round(seconds * make_params().simulation.log_rate)
    while not (plant.exists() and plant.read_text().count("\n") - 1 >= rows):  # - the header
        assert time.monotonic() < deadline, f"the stack did not fly {seconds:g} s"
        time.sleep(0.05)


def assert_nothing_lost(out: Path, failure: str, slack_s: float) -> None:
    """The run folder of an ended run is complete and readable: a summary marked incomplete with
    the phases flown, the run log up to within ``slack_s`` of the last mission instant (a killed
    component loses what it had not flushed), and a ground .tlog that pymavlink reads."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["incomplete"] is True and summary["completed"] is False
    assert failure in summary["failure"]
    assert summary["phases"][0]["name"] == "IDLE" and summary["phases"][-1]["end_s"] is None
    t = read_run_log(out)["t"]
    assert len(t) > 50 and np.all(np.diff(t) > 0)
    assert abs(t[-1] - summary["duration_s"]) <= slack_s, (t[-1], summary["duration_s"])
    tlog = mavutil.mavlink_connection(str(out / "ground.tlog"), dialect="development")
    kinds = set()
    while (m := tlog.recv_match()) is not None:
        kinds.add(m.get_type())
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "STATUSTEXT"} <= kinds
    assert "BAD_DATA" not in kinds


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_run_keeps_its_logs_and_says_it_is_incomplete(tmp_path, sig):
    proc = subprocess.Popen(
        run_args(tmp_path, find_free_instance(), 600.0), stdout=subprocess.PIPE, text=True
    )
    try:
        wait_until_simulating(proc, tmp_path)
        time.sleep(3.0)
        proc.send_signal(sig)
        proc.communicate(timeout=180)
        assert proc.returncode != 0
        label = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
        assert_nothing_lost(tmp_path, f"interrupted ({label})", slack_s=0.1)
    finally:
        stop(proc)


@pytest.mark.parametrize("victim", COMPONENTS)
def test_a_dead_component_stops_the_stack_and_is_named(tmp_path, victim):
    proc = subprocess.Popen(
        run_args(tmp_path, find_free_instance(), 600.0),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until_simulating(proc, tmp_path)
        wait_until_flown(tmp_path, 2.0)  # mid-run: two of the simulator's flushes on disk
        pids = children(proc.pid)
        assert set(pids) == set(COMPONENTS)
        os.kill(pids[victim], signal.SIGKILL)
        killed = time.monotonic()
        while any(alive(p) for p in pids.values()) and time.monotonic() - killed < 10:
            time.sleep(0.01)
        took = time.monotonic() - killed
        assert took < 2.0, f"the launcher took {took:.2f} s to stop the others"
        _, err = proc.communicate(timeout=180)  # then it merges the logs and plots what there is
        assert proc.returncode != 0
        assert f"{victim} died" in err
        assert not any(alive(p) for p in pids.values())
        # a killed component's CSV misses at most its last second of unflushed rows
        # (tools.run_folder.per_second); the others may fly on until the launcher stops them
        assert_nothing_lost(tmp_path, f"{victim} died", slack_s=2.5)
    finally:
        stop(proc)


def test_two_instances_run_side_by_side(tmp_path):
    first = find_free_instance()
    second = find_free_instance(first + 1)
    runs = {
        "a": (first, ("wind.speed=7", *OVERRIDES)),
        "b": (second, ("wind.speed=9", *OVERRIDES)),
    }
    procs = {
        k: subprocess.Popen(
            run_args(tmp_path / k, inst, 20.0, *sets),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k, (inst, sets) in runs.items()
    }
    try:
        for p in procs.values():
            _, err = p.communicate(timeout=300)
            assert p.returncode == 1, err  # cut short by --max-time: the mission did not complete
            assert "did not complete: not landed after 20 s" in err
        for k, (_, sets) in runs.items():
            ref_dir = tmp_path / f"{k}-in-process"
            in_process_reference(ref_dir, 20.0, *sets)
            for name in ("plant.csv", "flight.csv", "mission.csv", "log.parquet"):
                assert (tmp_path / k / name).read_bytes() == (ref_dir / name).read_bytes()
        # different winds: different flights (each stack flew its own)
        assert (tmp_path / "a" / "plant.csv").read_bytes() != (
            tmp_path / "b" / "plant.csv"
        ).read_bytes()
    finally:
        for p in procs.values():
            stop(p)
