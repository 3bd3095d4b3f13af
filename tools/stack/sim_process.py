"""``awe-sitl sim``: the plant process. Owns simulated time; MAVLink HIL endpoint (sends
HIL_STATE_QUATERNION + HIL_SENSOR at every flight-software instant, with HIL_GPS at 10 Hz, in one
datagram; receives HIL_ACTUATOR_CONTROLS); the winch drive on Zenoh
(publishes the drive state, takes the torque command); the anemometer and the ground truth.

Lockstep: after sending what a step's instants need, it waits for the actuator controls and the
torque of the same time stamp, then integrates. Real time: it paces to the wall clock and holds the
newest inputs that arrived; but it does not run ahead of a late flight software: while the newest
actuator command answers a sample older than ``stack.realtime_max_command_age`` of simulated time
it waits for a newer one, and the same for the winch torque; simulated time slips behind the wall
clock by the wait (tools/stack/realtime_inputs.py; counted and logged). A lockstep wait sends the
HIL sample again when its answer does not come (a lost datagram, docs/links.md "Lockstep over a
lossy link").

Winch controller lost (its liveliness token gone; in real time also no torque for
failsafe.winch_timeout): the drive stops waiting for torque and holds the tether on its own
(sim/drive_failsafe.py). A restarted controller re-joins: once its token is back and its first
torque has come, the drive waits for its torque again from the next winch instant on.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import zenoh
from pymavlink.dialects.v20 import common as mavlink

from links.hil import GPS_RATE, ActuatorControls, gps_message, hil_messages
from links.winch import Anemometer, DriveCommand, DriveState, Truth
from sim.drive_failsafe import DriveFailsafe
from sim.simulator import PLANT_COLUMNS, Simulator
from tools.run_folder import TimeSeriesLog, per_second
from tools.stack.component import ComponentContext, lockstep_spin
from tools.stack.liveliness import Liveliness, record_at
from tools.stack.mavlink_udp import MavlinkUdp, link_counters, link_faults
from tools.stack.realtime_inputs import LatePeers, checked_actuators
from tools.stack.zenoh_link import ZenohLinks, session_config

COMPONENT_ID = mavlink.MAV_COMP_ID_USER1  # the simulator's MAVLink component id


def _wait_for_flight_software(hil: MavlinkUdp, timeout: float) -> None:
    hil.wait_for(lambda msgs: hil.peer, timeout, "flight software on the HIL port")


def _actuators_at(
    hil: MavlinkUdp, time_usec: int, timeout: float, sample: bytes
) -> ActuatorControls:
    """The actuator controls answering the sample of ``time_usec`` (the datagram ``sample``, sent
    again while they do not come)."""

    def controls(msgs: list) -> ActuatorControls | None:
        for m in msgs:
            if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == time_usec:
                return checked_actuators(hil, m)
        return None

    what = f"HIL_ACTUATOR_CONTROLS for t = {time_usec} us"
    return hil.wait_for(controls, timeout, what, resend=sample)


@contextlib.contextmanager
def _report_at_exit(ctx: ComponentContext, late: LatePeers) -> Iterator[None]:
    """Real time: log the waits for late components on the way out (also when stopped)."""
    try:
        yield
    finally:
        if ctx.realtime:
            ctx.log(late.report())


def _say(ctx: ComponentContext, message: str | None) -> None:
    if message is not None:
        ctx.log(message)


def run_sim(ctx: ComponentContext) -> None:
    params, s = ctx.params, ctx.schedule
    st = params.stack
    sim = Simulator(params)
    ctx.log("loading the plant kernels (the first run after an install compiles them: ~30 s)")
    loading = time.monotonic()
    sim.load_kernels()  # before the first sample: never compile inside the loop
    if (took := time.monotonic() - loading) > 2.0:
        ctx.log(f"compiled the plant kernels in {took:.1f} s (later runs load them from the cache)")
    hil = MavlinkUdp(
        st.system_id, COMPONENT_ID, bind=(ctx.host, ctx.ports.hil), only_peer=True,
        faults_out=link_faults(params.faults, "hil", "hil/sim"), spin=lockstep_spin(ctx),
    )  # fmt: skip
    cfg = session_config(ctx.host, ctx.ports.zenoh, False, st.zenoh_protocol, st.zenoh_config_file)
    f = params.faults
    # real time: waits for a late flight software or winch controller
    late = LatePeers(st.realtime_max_command_age, ctx.speed, f.hil_delay, f.zenoh_delay, ctx.log)
    with (
        zenoh.open(cfg) as session,
        TimeSeriesLog(
            ctx.out / "plant.csv", PLANT_COLUMNS, per_second(params.simulation.log_rate)
        ) as log,
        link_counters(ctx, {"hil": hil}),
        ZenohLinks(ctx, session) as z,
        _report_at_exit(ctx, late),
    ):
        _token = session.liveliness().declare_token(f"{st.key_prefix}/sim/alive")
        drive_out = z.outbox(DriveState)
        truth_out = z.outbox(Truth)
        wind_out = z.outbox(Anemometer)
        torque_in = z.inbox(DriveCommand)
        winch_alive = Liveliness(session, st.key_prefix, "winch")
        drive_failsafe = DriveFailsafe(params)
        _wait_for_flight_software(hil, st.startup_timeout)
        for out in (drive_out, truth_out, wind_out):
            out.wait_subscribed(st.startup_timeout)
        # the wind the ground station saw before the run, ahead of the first instant's reading
        for reading in sim.anemometer_history(params.supervisor.gust_window):
            wind_out.put(reading)
        mode = " in real time" if ctx.realtime else " in lockstep"
        if hil.spin > 0.0:  # bench figures differ by ~1.35x with and without (docs/links.md)
            mode += f" (HIL waits poll {hil.spin * 1e3:g} ms before they sleep)"
        ctx.log("all peers up, simulating" + mode)
        timeout = st.startup_timeout  # the first replies may wait for the peers' imports
        wall0 = time.monotonic()
        gps_period = round(params.simulation.physics_rate / GPS_RATE)
        while True:
            k = sim.step_count
            t_us = sim.time_usec
            fsw_tick, winch_tick = k % s.fsw == 0, k % s.winch == 0
            # the HIL sample first: the flight software's round trip is the longest
            if fsw_tick:
                sample = sim.hil_sample()
                msgs = hil_messages(hil.mav, sample)
                if k % gps_period == 0:  # in the same datagram: one wake-up of the firmware
                    msgs = (*msgs, gps_message(hil.mav, sample))
                sent = hil.send(*msgs)
            if winch_tick:
                drive_out.put(sim.drive_state())
            if k % s.mission == 0:
                truth_out.put(sim.truth())
                wind_out.put(sim.anemometer())
            if ctx.realtime:
                lag = wall0 + late.slipped + sim.t / ctx.speed - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                actuators = late.actuators(hil, t_us, fsw_tick)
                if actuators is not None:
                    sim.apply_actuators(actuators)
                waits_for_winch = winch_tick and not drive_failsafe.lost
                torque = late.torque(torque_in, t_us, waits_for_winch, winch_alive)
                if torque is not None:
                    _say(ctx, drive_failsafe.commanded(sim.t))
                    sim.apply_torque(torque)
                if winch_tick:
                    _say(ctx, drive_failsafe.check(sim.t, winch_alive.lost))
                    if drive_failsafe.lost:
                        sim.apply_torque(drive_failsafe.torque(sim.drive_state()))
            else:
                if fsw_tick:
                    sim.apply_actuators(_actuators_at(hil, t_us, timeout, sent))
                if winch_tick:
                    torque = None
                    if not drive_failsafe.lost:
                        torque = record_at(torque_in, t_us, timeout, winch_alive)
                        if torque is None:  # the controller is gone: the drive's own law
                            _say(ctx, drive_failsafe.check(sim.t, controller_gone=True))
                    elif winch_alive.alive and torque_in.latest() is not None:
                        # a restarted controller answers the drive states: lockstep from the
                        # next winch instant on (this one is held still)
                        _say(ctx, drive_failsafe.commanded(sim.t))
                    if torque is None:
                        torque = drive_failsafe.torque(sim.drive_state())
                    sim.apply_torque(torque)
                timeout = st.lockstep_timeout
            if k % s.log == 0:
                log.write(sim.log_row())
            sim.advance(s.next_event(k))
