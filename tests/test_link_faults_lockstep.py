"""The HIL lockstep exchange over a faulty loopback link, without the plant or the processes: the
simulator's side (tools.stack.sim_process) sends each sample again until its answer comes, the
flight software's side (tools.stack.firmware_process.HilReceiver) takes each sample once and
answers a repeat again. With 10 % loss, duplication and reordering each way, every instant gets
exactly the answer it would have had without faults."""

from __future__ import annotations

import struct
import threading

from pymavlink.dialects.v20 import common as mavlink

from links.hil import ActuatorControls, HilSample, actuator_message, hil_messages
from links.packet_faults import FaultLevels, PacketFaults, stream_seed
from tools.stack.firmware_process import HilReceiver
from tools.stack.mavlink_udp import MavlinkUdp
from tools.stack.sim_process import _actuators_at

INSTANTS = 300
LEVELS = FaultLevels(loss=0.1, duplicate=0.1, reorder=0.1)


def _sample(time_usec: int) -> HilSample:
    return HilSample(
        time_usec, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 473977420, 85455940, 488000, 0, 0, 0,
        0, 0, 0, 0, -1000, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0), (0.2, 0.0, 0.4), 1013.0, 0.0,
        0.0, 15.0,
    )  # fmt: skip


def _answer(time_usec: int) -> ActuatorControls:
    """The flight software's answer, a function of the sample's time only (so it can be checked)."""
    return ActuatorControls(time_usec, ((time_usec % 997) / 997.0,) + (0.0,) * 15, True)


def test_every_instant_gets_its_own_answer_through_loss_duplication_and_reordering():
    sim = MavlinkUdp(1, mavlink.MAV_COMP_ID_USER1, only_peer=True,
                     faults_out=PacketFaults(LEVELS, stream_seed(1, "hil/sim")))  # fmt: skip
    fsw = MavlinkUdp(1, 1, peer=("127.0.0.1", sim.port), only_peer=True,
                     faults_out=PacketFaults(LEVELS, stream_seed(1, "hil/firmware")))  # fmt: skip
    taken: list[int] = []
    errors: list[BaseException] = []

    def flight_software() -> None:
        receiver = HilReceiver(fsw)
        try:
            for k in range(INSTANTS):
                sample = receiver.next(10.0, announce=k == 0)
                taken.append(sample.time_usec)
                receiver.answer(
                    fsw.send(actuator_message(fsw.mav, _answer(sample.time_usec), True))
                )
            # the last answer may be lost: keep answering repeats until the simulator is done
            while not done.is_set():
                receiver.feed(fsw.recv(0.01))
        except BaseException as exc:  # reported by the test thread
            errors.append(exc)

    done = threading.Event()
    thread = threading.Thread(target=flight_software, daemon=True)
    thread.start()
    try:
        sim.wait_for(lambda msgs: sim.peer, 10.0, "flight software")
        applied = []
        for k in range(INSTANTS):
            t = 4000 * k
            sent = sim.send(*hil_messages(sim.mav, _sample(t)))
            applied.append(_actuators_at(sim, t, 10.0, sent))
    finally:
        done.set()
        thread.join(5.0)
        sim.close()
        fsw.close()
    assert not errors, errors
    assert taken == [4000 * k for k in range(INSTANTS)]  # each sample once, in order
    for k, a in enumerate(applied):
        want = _answer(4000 * k)
        assert a.time_usec == want.time_usec
        assert a.controls[0] == actuator_value(want.controls[0])
    # the faults were there, and the resends made up for them
    c_sim, c_fsw = sim.faults_out.counts, fsw.faults_out.counts
    assert c_sim.dropped > 0 and c_fsw.dropped > 0 and c_sim.reordered > 0
    assert sim.resent > 0


def actuator_value(v: float) -> float:
    """The value as HIL_ACTUATOR_CONTROLS carries it (float32)."""
    return struct.unpack("<f", struct.pack("<f", v))[0]
