"""Components killed mid-flight (faults.kill_winch_time, faults.kill_supervisor_time) and the
failsafes that land the drone (docs/reliability.md).

One-cycle pumping missions with a short traction. The flights are deterministic: in the reference
(the same overrides, no fault) TRACTION starts at 41.28 s, so the winch controller is killed
3.7 s into it; the tests check from the phase log that the kill hit TRACTION, so a change of the
timeline fails here loudly. The lockstep test stops the mission a few seconds after the abort (the
processes are the point: the kill, no hang, the drive's take-over, the abort); the in-process
flight of the same fault, which lockstep reproduces bit for bit, flies on to the landing.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from firmware_py.flight_software import LANDING_SLOW_HEIGHT, LANDING_SPEED, TOUCHDOWN_TIME
from firmware_py.modes import FlightMode
from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import create_run_folder, read_log
from tools.stack.stack_run import run_stack
from tools.stack.testing import free_instance

MISSION = (
    "supervisor.strategy=rotation",
    "supervisor.start_distance=150",
    "supervisor.start_elevation=0.52",
    "tethered.loops=up",
    "supervisor.cycles=1",
    "supervisor.traction_end_length=170",
    "supervisor.reentry_end_length=150",
)
TRACTION_START = 41.28  # s, in the reference flight of MISSION
KILL_WINCH = 45.0  # s: 3.7 s into traction
LOCKSTEP_END = 49.0  # s: the lockstep run's --max-time, 4 s after the abort
#: Bounds stated for the landings (simulated s after the kill); measured in
#: docs/reliability.md: winch 56 s, supervisor 24.5 s (killed in the take-off).
WINCH_LANDING_BOUND = 150.0
SUPERVISOR_LANDING_BOUND = 60.0
#: The transition to hover out of taut-tether flight takes at most this [s] (3.8-5.4 s measured).
TRANSITION_BOUND = 10.0
#: The transition to hover out of traction: largest climb above its start [m] and fastest
#: descent [m/s] (measured 20 m and 14.7-15.8 m/s).
ZOOM_BOUND = 30.0
DIVE_BOUND = 20.0


def phase_at(summary: dict, t: float) -> str:
    """The phase the supervisor was in just before ``t`` [s]."""
    for p in summary["phases"]:
        if p["start_s"] < t <= (p["end_s"] if p["end_s"] is not None else math.inf):
            return p["name"]
    raise AssertionError(f"no phase at t = {t}")


def assert_no_zoom(log: dict) -> None:
    """The transition to hover out of 30 m/s taut flight (flight mode TRANSITION_BACK) climbs at
    most ZOOM_BOUND above its start and dives no faster than DIVE_BOUND, and the hover after it
    climbs at most ZOOM_BOUND above the transition's highest point. Before the back
    transition kept its thrust in the allocator, these flights zoomed up 118-167 m and dived at
    35-41 m/s (docs/reliability.md)."""
    back = log["mode"] == FlightMode.TRANSITION_BACK
    start = int(np.argmax(back))
    assert back.any() and log["z"][back].max() - log["z"][start] < ZOOM_BOUND
    assert -log["vz"][back].min() < DIVE_BOUND
    # nor does the hover that takes over climb far above it (with the hover's tilt limit on the
    # altitude-holding force, the failsafe hover climbed from 83 to 177 m; docs/control.md)
    after = log["t"] > log["t"][back][-1]
    assert log["z"][after].max() < log["z"][back].max() + ZOOM_BOUND


def in_process(out: Path, max_time: float, *overrides: str) -> dict:
    params = make_params(*MISSION, *overrides)
    create_run_folder(out, "pumping", params)
    return run_in_process(params, PumpingMission(params, False, max_time), out)


@pytest.fixture(scope="module")
def winch_killed_in_process(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("winch-killed")
    return out, in_process(out, 300.0, f"faults.kill_winch_time={KILL_WINCH}")


def test_winch_killed_in_traction_the_drone_lands_and_the_tether_holds(winch_killed_in_process):
    out, summary = winch_killed_in_process
    params = make_params(*MISSION)
    assert phase_at(summary, KILL_WINCH) == "TRACTION"
    assert TRACTION_START < KILL_WINCH
    assert summary["abort_reason"] == "winch controller lost"
    assert summary["faults"] == [f"winch killed (injected fault) at t = {KILL_WINCH:g} s"]
    assert summary["incomplete"] is True
    names = [p["name"] for p in summary["phases"]]
    log = {k: np.asarray(v) for k, v in read_log(out / "log.csv").items()}
    # the abort path from traction, no further traction or reentry, and no landing glide
    # (supervisor.abort_target: it would fly further than the braked drum's tether)
    assert names[names.index("TRACTION") + 1 :] == [
        "TRANSITION_TO_HOVER",
        "HOVER_TO_PAD",
        "LANDING",
        "LANDED",
    ]
    assert summary["landed"] and summary["touchdown_distance_m"] < 1.0
    assert summary["duration_s"] - KILL_WINCH < WINCH_LANDING_BOUND
    assert log["tether_force"].max() <= params.tether.breaking_force
    assert summary["max_tether_force_n"] <= params.tether.breaking_force
    # on the pad at the end: landed, and disarmed (rotors stopped) at the mission's last instant
    assert log["landed"][-1] == 1.0 and log["z"][-1] < 1.0
    assert all(log[f"rotor{i}_cmd_rpm"][-1] == 0.0 for i in range(1, 5))
    # after the kill the drive's own law: never above the hold force's torque
    hold = params.failsafe.winch_hold_force * params.winch.radius
    after = log["t"] >= KILL_WINCH
    assert np.abs(log["winch_torque"][after]).max() <= hold + 1e-6
    assert_no_zoom(log)


#: Kill instants and winds beyond the test above (docs/reliability.md, "The winch kill's
#: landing"), each of which once failed: at 7 m/s, 42.5 s and 44.0 s zoomed to 183 and 205 m (the
#: allocator ran the hover at 2.9 g for a sliver of yaw moment); at 13 m/s, 42.5 s never ended
#: its transition to hover (held by the braked tether at the wind's airspeed) and 47.0 s glided
#: past the ground station until its slack tether snatched taut at 1145 N.
KILLS_ELSEWHERE = [(7.0, 42.5), (7.0, 44.0), (13.0, 42.5), (13.0, 47.0)]


@pytest.mark.parametrize(("wind", "kill"), KILLS_ELSEWHERE)
def test_a_winch_killed_at_other_instants_and_winds_lands_as_promptly(tmp_path, wind, kill):
    summary = in_process(tmp_path, 300.0, f"wind.speed={wind}", f"faults.kill_winch_time={kill}")
    params = make_params(*MISSION)
    assert phase_at(summary, kill) == "TRACTION"
    assert summary["abort_reason"] == "winch controller lost"
    assert summary["landed"] and summary["touchdown_distance_m"] < 1.0
    assert summary["duration_s"] - kill < WINCH_LANDING_BOUND
    (back,) = [p for p in summary["phases"] if p["name"] == "TRANSITION_TO_HOVER"]
    assert back["end_s"] - back["start_s"] < TRANSITION_BOUND
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    assert_no_zoom(log)
    # within the winch's own limit, not only the tether's strength
    assert log["tether_force"][log["t"] >= kill].max() < params.winch_control.max_force


def test_winch_killed_in_lockstep_the_drive_and_the_supervisor_carry_on(
    tmp_path, winch_killed_in_process
):
    """The winch controller's process dies by SIGKILL in traction: the launcher counts it as the
    injected fault, the simulator's drive holds the tether, the supervisor aborts with the reason,
    nobody waits for the dead one, and the lockstep flight is the in-process flight."""
    params = make_params(*MISSION, f"faults.kill_winch_time={KILL_WINCH}")
    out = create_run_folder(tmp_path / "lockstep", "pumping", params)
    mission = ["--mission", "pumping", "--max-time", repr(LOCKSTEP_END)]
    summary, result = run_stack(out, mission, free_instance(), progress=False)
    assert result.ok, result.reason  # the supervisor finished: no timeout, no crash
    assert len(result.faults) == 1 and result.faults[0].startswith("winch killed (injected")
    assert summary["faults"] == list(result.faults) and summary["incomplete"] is True
    assert summary["components_exit"]["winch"] == -9
    assert phase_at(summary, KILL_WINCH) == "TRACTION"
    assert summary["abort_reason"] == "winch controller lost"
    assert summary["failure"].startswith(f"not landed after {LOCKSTEP_END:.0f} s (")  # cut short
    logs = out / "logs"
    assert f"fault: killed (SIGKILL) at t = {KILL_WINCH:.3f} s" in (logs / "winch.log").read_text()
    assert (
        f"winch controller lost at t = {KILL_WINCH:.3f} s (its token is gone): the drive holds"
        in (logs / "sim.log").read_text()
    )
    assert (
        "winch controller lost at t = 45.000 s: aborting" in (logs / "supervisor.log").read_text()
    )
    # the same flight as in-process, value for value, up to where the lockstep run stopped
    ref_out, _ = winch_killed_in_process
    with (out / "plant.csv").open() as a, (ref_out / "plant.csv").open() as b:
        got, ref = list(csv.reader(a)), list(csv.reader(b))
    assert len(got) > 1 and got == ref[: len(got)]
    force = np.array([float(r[got[0].index("tether_force")]) for r in got[1:]])
    assert force.max() <= params.tether.breaking_force


def test_supervisor_killed_in_traction_the_vehicle_holds_transitions_and_lands(tmp_path):
    """In-process: the flight software's failsafe after the supervisor dies in traction."""
    delay = 2.0
    summary = in_process(
        tmp_path,
        300.0,
        "faults.kill_supervisor_time=45",
        f"failsafe.supervisor_land_delay={delay}",
    )
    assert phase_at(summary, 45.0) == "TRACTION" and summary["phases"][-1]["end_s"] is None
    events = summary["faults"]
    assert events[0] == "supervisor killed (injected fault) at t = 45 s"
    times = [float(e.split(" s: ")[0].removeprefix("t = ")) for e in events[1:]]
    texts = [e.split(" s: ")[1] for e in events[1:]]
    assert texts == [
        f"Supervisor lost: hold TETHERED {delay:g} s",
        "Supervisor lost: transition to hover",
        "Supervisor lost: landing on the spot",
        "Supervisor lost: landed, disarmed",
    ]
    assert times[0] == pytest.approx(45.0, abs=0.01)
    assert times[1] == pytest.approx(45.0 + delay, abs=0.01)
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    params = make_params(*MISSION)
    # landed within the hold, the transition, and a descent from the highest point at the
    # landing's rates (control.max_descent_rate, then LANDING_SPEED below LANDING_SLOW_HEIGHT);
    # the transition no longer dives at 15 m/s to get there sooner (docs/reliability.md)
    after = log["t"] >= 45.0 + delay
    height = log["z"][after].max() - params.ground.gear_height
    descent = (height - LANDING_SLOW_HEIGHT) / params.control.max_descent_rate
    descent += LANDING_SLOW_HEIGHT / LANDING_SPEED + TOUCHDOWN_TIME
    assert times[3] - 45.0 < delay + TRANSITION_BOUND + descent + 2.0
    assert times[2] - times[1] < TRANSITION_BOUND
    assert log["tether_force"].max() <= params.tether.breaking_force
    assert log["landed"][-1] == 1.0  # and disarmed: the rotors stopped
    assert all(log[f"rotor{i}_cmd_rpm"][-1] == 0.0 for i in range(1, 5))
    assert log["z"][-1] < 1.0 and math.hypot(log["x"][-1], log["y"][-1]) > 20.0  # on the spot
    assert_no_zoom(log)


def test_supervisor_killed_the_flight_software_lands_and_the_run_ends(tmp_path):
    """Across processes: the supervisor dies by SIGKILL during the take-off; the flight software
    stops waiting for it, holds, lands on the spot, disarms and exits 0, and the launcher ends
    the run there (incomplete, with the reason)."""
    kill, delay = 5.0, 1.0
    params = make_params(
        *MISSION, f"faults.kill_supervisor_time={kill}", f"failsafe.supervisor_land_delay={delay}"
    )
    out = create_run_folder(tmp_path / "lockstep", "pumping", params)
    summary, result = run_stack(out, ["--mission", "pumping"], free_instance(), progress=False)
    assert not result.ok and result.failed_component is None
    assert result.reason == "supervisor lost (injected fault); firmware ended the run"
    assert result.faults[0].startswith("supervisor killed (injected fault)")
    assert summary["incomplete"] is True and summary["completed"] is False
    assert summary["components_exit"]["firmware"] == 0
    assert summary["components_exit"]["supervisor"] == -9
    log_text = (out / "logs" / "supervisor.log").read_text()
    assert "TAKEOFF (cycle 0)" in log_text and f"killed (SIGKILL) at t = {kill:.3f} s" in log_text
    firmware = (out / "logs" / "firmware.log").read_text()
    steps = [line.split(": ", 2)[2] for line in firmware.splitlines() if "failsafe at t" in line]
    assert steps == [
        f"Supervisor lost: hold HOVER {delay:g} s",
        "Supervisor lost: landing on the spot",
        "Supervisor lost: landed, disarmed",
    ]
    times = [
        float(line.split("t = ")[1].split(" s")[0])
        for line in firmware.splitlines()
        if "failsafe at t" in line
    ]
    assert times[0] == pytest.approx(kill, abs=0.01)
    assert times[-1] - kill < SUPERVISOR_LANDING_BOUND
    flight = read_log(out / "flight.csv")
    assert flight["landed"][-1] == 1.0 and flight["rotor1_cmd_rpm"][-1] == 0.0
    assert json.loads((out / "summary.json").read_text())["faults"] == list(result.faults)
