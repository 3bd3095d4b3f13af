"""The seeded packet-fault model (links/packet_faults.py) and the numbered commands
(links/command_sequence.py), without sockets: the statistics can fail, the times are passed in."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Faults
from links.command_sequence import (
    CommandReceiver,
    CommandSender,
    numbered_params,
    sequence_of,
)
from links.ground import Action, DroneCommand, command_from_params
from links.packet_faults import FaultLevels, PacketFaults, stream_seed

N = 100_000


def _within_4_sigma(count: int, n: int, p: float) -> bool:
    return abs(count - n * p) <= 4 * math.sqrt(n * p * (1 - p))


def test_loss_fraction_is_the_level_within_4_sigma():
    faults = PacketFaults(FaultLevels(loss=0.2), seed=1)
    delivered = [d for i in range(N) for d in faults.submit(i, 0.0)]
    assert _within_4_sigma(faults.counts.dropped, N, 0.2), faults.counts
    assert len(delivered) == N - faults.counts.dropped
    assert delivered == sorted(delivered)  # no reordering asked for: in order
    assert len(set(delivered)) == len(delivered)  # and no copies


def test_duplicates_and_holds_happen_at_their_levels():
    faults = PacketFaults(FaultLevels(duplicate=0.1, reorder=0.05), seed=2)
    delivered = [d for i in range(N) for d in faults.submit(i, 0.0)]
    delivered += faults.due(1.0)  # a last held one, released by its time limit
    c = faults.counts
    assert _within_4_sigma(c.duplicated, N, 0.1), c
    # one is held at a time: after a held one, the next is not, so a share p / (1 + p) is held
    assert _within_4_sigma(c.reordered, N, 0.05 / (1 + 0.05)), c
    assert len(delivered) == N + c.duplicated
    assert set(delivered) == set(range(N))  # nothing lost


def test_a_delayed_datagram_is_never_delivered_early():
    faults = PacketFaults(FaultLevels(delay=0.05), seed=3)
    sent_at = {}
    delivered_at = {}
    t = 0.0
    for i in range(2000):
        t += 0.001 * (i % 7)  # uneven sending times
        sent_at[i] = t
        for d in faults.submit(i, t):
            delivered_at[d] = t
        for d in faults.due(t + 0.0005):
            delivered_at[d] = t + 0.0005
    for d in faults.due(t + 1.0):
        delivered_at[d] = t + 1.0
    assert set(delivered_at) == set(sent_at)
    late = [delivered_at[i] - sent_at[i] for i in sent_at]
    assert min(late) >= 0.05
    assert faults.due(t + 2.0) == [] and faults.next_due() is None


def test_next_due_says_when_to_wake_up():
    faults = PacketFaults(FaultLevels(delay=0.2), seed=4)
    assert faults.submit(b"a", 1.0) == []
    assert faults.next_due() == pytest.approx(1.2)
    assert faults.due(1.19) == []
    assert faults.due(1.2) == [b"a"]


def test_reorder_really_swaps():
    faults = PacketFaults(FaultLevels(reorder=1.0), seed=5)
    assert faults.submit("a", 0.0) == []  # held back
    assert faults.submit("b", 0.0) == ["b", "a"]  # b passes it; a follows at once
    assert faults.counts.reordered == 1
    # always holding: every second datagram is held, and the order is swapped pairwise
    got = [d for x in "cdef" for d in faults.submit(x, 0.0)]
    assert got == ["d", "c", "f", "e"]


def test_a_held_datagram_goes_out_after_its_time_limit():
    faults = PacketFaults(FaultLevels(reorder=1.0), seed=6, max_hold=0.1)
    assert faults.submit("last", 0.0) == []
    assert faults.next_due() == pytest.approx(0.1)
    assert faults.due(0.09) == []
    assert faults.due(0.1) == ["last"]


def test_same_seed_same_sequence_and_directions_differ():
    levels = FaultLevels(loss=0.3, duplicate=0.1, reorder=0.1)

    def run(seed: int) -> list[int]:
        f = PacketFaults(levels, seed)
        return [d for i in range(5000) for d in f.submit(i, 0.0)]

    a = stream_seed(7, "supervisor/firmware")
    b = stream_seed(7, "supervisor/supervisor")
    assert run(a) == run(a)
    assert run(a) != run(b)
    assert stream_seed(7, "hil/sim") != stream_seed(8, "hil/sim")


def test_more_loss_drops_a_superset():
    def dropped(loss: float) -> set[int]:
        f = PacketFaults(FaultLevels(loss=loss), seed=9)
        return set(range(N // 10)) - {d for i in range(N // 10) for d in f.submit(i, 0.0)}

    low, high = dropped(0.1), dropped(0.2)
    assert low < high


def test_levels_come_from_the_faults_group():
    faults = Faults(ground_loss=0.2, ground_delay=0.01, hil_duplicate=0.05)
    assert FaultLevels.of(faults, "ground") == FaultLevels(0.2, 0.01, 0.0, 0.0)
    assert FaultLevels.of(faults, "hil") == FaultLevels(0.0, 0.0, 0.05, 0.0)
    assert not FaultLevels.of(Faults(), "ground").active


# --- numbered commands ---------------------------------------------------------------------------


def test_the_number_travels_in_param7_and_the_command_decodes_as_before():
    cmd = DroneCommand.make(Action.FLY_TETHERED_PATTERN, 0.0, 0.4, 0.5, 0.3, 1.0)
    params = numbered_params(cmd, 42)
    assert sequence_of(params) == 42
    assert command_from_params(params) == command_from_params(cmd.params())
    assert sequence_of(cmd.params()) is None  # NaN: unnumbered
    assert sequence_of([0.0] * 6 + [1.5]) is None


def _link(sender: CommandSender, receiver: CommandReceiver, lost: set[int], rounds: int):
    """``rounds`` mission instants; instant k issues command k; the datagrams numbered in
    ``lost`` (commands and acknowledgements alike, counted from 0) are lost."""
    executed: list[int] = []
    datagram = 0
    for k in range(rounds):
        batch = sender.to_send([DroneCommand.make(Action.HOVER_TO, k, 0, 10, 0)])
        if datagram not in lost:
            acks = []
            for seq, cmd in batch:
                result = receiver.check(seq)
                if result is None:
                    executed.append(int(cmd.args[0]))
                    result = mavlink.MAV_RESULT_ACCEPTED
                    receiver.done(seq, result)
                acks.append((seq, result))
            datagram += 1
            for seq, result in acks:
                if datagram not in lost:
                    sender.on_ack(seq, result)
                datagram += 1
        else:
            datagram += 1
    return executed


def test_lost_commands_and_acks_are_repeated_and_executed_once_in_order():
    sender, receiver = CommandSender(), CommandReceiver()
    executed = _link(sender, receiver, lost={0, 2, 3, 7, 8, 9, 15}, rounds=12)
    assert executed == list(range(len(executed)))  # once each, in order
    assert len(executed) >= 10
    assert sender.repeats > 0 and receiver.repeats > 0


def test_without_loss_nothing_is_repeated():
    sender, receiver = CommandSender(), CommandReceiver()
    assert _link(sender, receiver, lost=set(), rounds=20) == list(range(20))
    assert sender.repeats == 0 and receiver.repeats == 0 and sender.unacknowledged == 0


def test_a_repeat_gets_the_result_it_had_and_an_unseen_old_number_is_cancelled():
    receiver = CommandReceiver()
    assert receiver.check(1) is None
    receiver.done(1, mavlink.MAV_RESULT_DENIED)
    assert receiver.check(3) is None
    receiver.done(3, mavlink.MAV_RESULT_ACCEPTED)
    assert receiver.check(1) == mavlink.MAV_RESULT_DENIED  # again: not executed
    assert receiver.check(2) == mavlink.MAV_RESULT_FAILED  # would undo command 3
    assert receiver.check(None) is None  # an unnumbered command runs every time
