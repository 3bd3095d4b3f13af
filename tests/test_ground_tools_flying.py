"""Ground tools fly the vehicle: ``awe-sitl up`` (idle stack in real time) flown from a pymavlink
client the way QGroundControl does it, and from MAVSDK-Python. (A separate module from
test_ground_tools.py, whose stack would otherwise share the CPUs with these real-time runs.)"""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import common as mavlink

from links.hil import lat_lon_of
from tools.run_folder import read_log
from tools.stack.testing import command, receive, receive_saying, stack_speed, stop_launcher

#: Simulated seconds of traction flown before Return is asked for.
TRACTION_S = 10.0
#: Mean change of a rotor's speed between two plant-log rows (50 Hz) in those first seconds of
#: traction [rpm]: lockstep 100, real time 117 at 4x and 137 at 3x (2026-12-15); 355-831 when the
#: real-time flight software stepped its controllers again on samples it had used (clock jitter).
MAX_TRACTION_ROTOR_JUMP = 250.0


def heartbeat_where(conn, test, timeout: float):
    """The vehicle's next HEARTBEAT for which ``test`` holds; a timeout tells what it said."""
    where = lambda m: m.get_srcComponent() == 1 and test(m)  # noqa: E731
    return receive_saying(conn, "HEARTBEAT", timeout, where=where)[0]


def test_up_flies_what_a_ground_station_asks(awe_stack):
    """awe-sitl up: arm, take off, hold, land, with refusals that say why (3x real time)."""
    gcs = awe_stack.client
    armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    # Mission mode without a mission: refused, with the reason
    assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4) == mavlink.MAV_RESULT_DENIED
    text = receive(gcs, "STATUSTEXT")
    assert "no mission" in text.text
    assert command(gcs, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_DENIED  # on the pad
    # QGroundControl's order: take-off first (NaN: the take-off altitude), then arm
    nan = math.nan
    takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
    assert command(gcs, takeoff, -1, 0, 0, nan, nan, nan, nan) == mavlink.MAV_RESULT_ACCEPTED
    assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    heartbeat_where(gcs, lambda m: m.base_mode & armed, 10)
    receive(gcs, "GLOBAL_POSITION_INT", 60, where=lambda m: m.relative_alt > 25_000)
    # in the air: disarming is refused, Hold is accepted and shown
    disarm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert command(gcs, disarm, 0) == mavlink.MAV_RESULT_DENIED
    assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == mavlink.MAV_RESULT_ACCEPTED
    hold = (4 << 16) | (3 << 24)
    heartbeat_where(gcs, lambda m: m.custom_mode == hold, 10)
    # Go to location (COMMAND_INT DO_REPOSITION, QGroundControl's and MAVSDK's way): 6 m north
    lat, lon = lat_lon_of(6.0, 0.0)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    gcs.mav.command_int_send(1, 1, frame, 192, 0, 0, -1, 1, 0, math.nan, lat, lon, 30.0)
    ack = receive(gcs, "COMMAND_ACK", 10, where=lambda m: m.command == 192)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    receive(gcs, "LOCAL_POSITION_NED", 60, where=lambda m: abs(m.x - 6.0) < 0.5)
    assert command(gcs, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
    on_ground = mavlink.MAV_LANDED_STATE_ON_GROUND
    receive(gcs, "EXTENDED_SYS_STATE", 90, where=lambda m: m.landed_state == on_ground)
    heartbeat_where(gcs, lambda m: not m.base_mode & armed, 20)  # disarmed on touchdown


def test_mavsdk_arms_takes_off_and_lands(awe_stack):
    """MAVSDK-Python (4.x, sync API) on the API port: arm, take off, land, with its telemetry."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import Telemetry

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as sdk:
        sdk.add_any_connection(f"udpin://127.0.0.1:{awe_stack.ports.api}")
        drone = sdk.first_autopilot(timeout_s=30.0)
        assert drone is not None, "MAVSDK found no autopilot"
        telemetry, action = Telemetry(drone), Action(drone)

        def until(test, timeout: float, what: str) -> None:
            deadline = time.monotonic() + timeout
            while not test():
                assert time.monotonic() < deadline, what
                time.sleep(0.1)

        until(lambda: telemetry.health_all_ok(), 30, "MAVSDK never saw the vehicle healthy")
        action.arm()
        until(lambda: telemetry.armed(), 10, "not armed")
        action.takeoff()
        until(lambda: telemetry.in_air(), 30, "never in the air")
        until(lambda: telemetry.position().relative_altitude_m > 20, 60, "no climb")
        action.land()
        until(lambda: not telemetry.in_air(), 90, "did not land")
        until(lambda: not telemetry.armed(), 20, "not disarmed after touchdown")


def test_a_ground_station_starts_power_generation_and_returns_it_from_traction(awe_stack):
    """awe-sitl up: the AWE phases are named modes; start power generation from the pad (refused
    while disarmed and when already running), see the phases and the tether telemetry, Hold refused
    while it runs, Return from taut-tether flight: the supervisor lands the drone on the pad."""
    from pymavlink import mavutil

    from firmware_py.modes import FlightMode
    from groundstation.supervisor import Phase
    from links.ground import AWE_START_GENERATION, phase_custom_mode, tool_custom_mode

    gcs = awe_stack.client
    request = mavlink.MAV_CMD_REQUEST_MESSAGE
    assert command(gcs, request, 435, 0) == mavlink.MAV_RESULT_ACCEPTED  # AVAILABLE_MODES
    first = receive(gcs, "AVAILABLE_MODES")
    modes = {first.mode_index: first}
    while len(modes) < first.number_modes:
        m = receive(gcs, "AVAILABLE_MODES")
        modes[m.mode_index] = m
    names = {m.custom_mode: m.mode_name for m in modes.values()}
    traction = phase_custom_mode(Phase.TRACTION)
    assert names[traction] == "AWE Traction" and names[(4 << 16) | (3 << 24)] == "Hold"

    assert command(gcs, AWE_START_GENERATION, 1, 0) == mavlink.MAV_RESULT_DENIED  # disarmed
    assert "arm first" in receive(gcs, "STATUSTEXT").text
    assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert command(gcs, AWE_START_GENERATION, 1, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert command(gcs, AWE_START_GENERATION, 1, 0) == mavlink.MAV_RESULT_DENIED  # running
    shown = heartbeat_where(gcs, lambda m: m.custom_mode == traction, 120)
    assert mavutil.mode_string_v10(shown) == "MISSION"  # what MAVProxy shows: a name it knows
    assert receive(gcs, "CURRENT_MODE", 5).custom_mode == traction
    # N: the tether pulls in traction (at the hand-over from the transition it may still be slack)
    pulls = lambda m: m.name == "TETHER_F" and m.value > 50.0  # noqa: E731
    receive_saying(gcs, "NAMED_VALUE_FLOAT", 10, where=pulls)
    assert heartbeat_where(gcs, lambda m: True, 5).custom_mode == traction  # still in traction
    time.sleep(TRACTION_S / stack_speed())
    assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == mavlink.MAV_RESULT_DENIED  # Hold
    rtl = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert command(gcs, rtl) == mavlink.MAV_RESULT_ACCEPTED  # from taut-tether flight
    heartbeat_where(gcs, lambda m: m.custom_mode == phase_custom_mode(Phase.LANDED), 150)
    on_ground = mavlink.MAV_LANDED_STATE_ON_GROUND
    receive(gcs, "EXTENDED_SYS_STATE", 10, where=lambda m: m.landed_state == on_ground)
    position = receive(gcs, "LOCAL_POSITION_NED", 5)
    assert math.hypot(position.x, position.y) < 2.0  # on the pad
    ready = tool_custom_mode(FlightMode.IDLE)
    heartbeat_where(gcs, lambda m: m.custom_mode == ready, 10)  # generation over: flight mode
    # the real-time flight software steps once per sample: the rotor commands in traction are
    # as smooth as in lockstep (the logs read whole once the stack has stopped)
    stop_launcher(awe_stack.proc)
    jump = rotor_speed_jump(awe_stack.out, Phase.TRACTION, TRACTION_S)
    assert jump < MAX_TRACTION_ROTOR_JUMP, jump


def rotor_speed_jump(run, phase, seconds: float) -> float:
    """Mean |change| of the rotor speeds between plant-log rows [rpm] over the first ``seconds``
    of ``phase`` (its times from the supervisor's log, which the launcher has not merged yet)."""
    mission = read_log(run / "mission.csv")
    start = next(t for t, p in zip(mission["t"], mission["phase"], strict=True) if p == phase)
    plant = read_log(run / "plant.csv")
    rows = [i for i, t in enumerate(plant["t"]) if start <= t < start + seconds]
    jumps = [
        abs(plant[f"rotor{r}_rpm"][i + 1] - plant[f"rotor{r}_rpm"][i])
        for i in rows[:-1]
        for r in range(1, 5)
    ]
    return sum(jumps) / len(jumps)
