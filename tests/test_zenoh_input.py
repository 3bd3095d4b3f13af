"""Bad input and faults on the Zenoh links, without the stack: every bad payload of the fuzzer is
refused by the records (links/winch.py), the loss model's statistics (links/message_faults.py),
and what an inbox makes of a lost record in lockstep (a real Zenoh session, in-process)."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import zenoh

from groundstation.supervisor import WinchMode
from links.message_faults import MessageFaults, lost_marker, lost_time
from links.winch import (
    KEYS,
    WIND_HISTORY_USEC,
    Anemometer,
    DriveCommand,
    DriveState,
    RecordError,
    WinchReport,
    WinchSetpoint,
)
from tools.stack.zenoh_fuzzing import SAMPLES, bad_payloads
from tools.stack.zenoh_link import Inbox, Outbox

PAYLOADS = 3000
#: The words of RecordError's messages, one for each kind of bad payload.
REASONS = ("bytes", "version", "record type", "not a number", "outside", "negative", "winch mode")
MODED = (WinchReport, WinchSetpoint)


@pytest.mark.parametrize("record", list(SAMPLES), ids=lambda r: KEYS[r.__name__])
def test_every_bad_payload_is_refused_and_the_genuine_record_is_not(record):
    assert record.unpack(SAMPLES[record].pack()) == SAMPLES[record]
    reasons = set()
    for data in bad_payloads(record, 1, PAYLOADS):
        with pytest.raises(RecordError) as refused:
            record.unpack(data)
        reasons |= {word for word in REASONS if word in str(refused.value)}
    # every kind of fault was tried and refused for its own reason
    expected = set(REASONS) - ({"winch mode"} if record not in MODED else set())
    expected -= {"outside"} if not record.LIMITS else set()
    assert reasons == expected


def test_a_nan_torque_or_an_unknown_mode_never_becomes_a_record():
    cmd = DriveCommand(5, 10.0).pack()
    for bad in (math.nan, math.inf, 1e6):
        with pytest.raises(RecordError):
            DriveCommand.unpack(cmd[:10] + np.float64(bad).tobytes())
    sp = bytearray(WinchSetpoint(5, 1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0)).pack())
    sp[10] = max(WinchMode) + 1  # one past the last winch mode
    with pytest.raises(RecordError, match="not a winch mode"):
        WinchSetpoint.unpack(bytes(sp))


def test_the_loss_model_loses_the_fraction_asked_independently_and_reproducibly():
    n, p = 20_000, 0.05
    model = MessageFaults(p, 0.0, 7, 1)
    lost = np.array([model.fate().lost for _ in range(n)])
    assert not lost[0]  # the first message always arrives
    sigma = math.sqrt(p * (1 - p) / n)
    assert abs(lost.mean() - p) < 4 * sigma  # 4 sigma: fails about once in 16 000 seeds
    after_loss = lost[1:][lost[:-1]]  # independent: a loss does not make the next one likelier
    assert abs(after_loss.mean() - p) < 4 * math.sqrt(p * (1 - p) / len(after_loss))
    again = MessageFaults(p, 0.0, 7, 1)
    assert [again.fate().lost for _ in range(n)] == lost.tolist()
    other = MessageFaults(p, 0.0, 7, 2)
    assert [other.fate().lost for _ in range(n)] != lost.tolist()  # each publisher its own
    assert not any(MessageFaults(0.0, 0.1, 7, 1).fate().lost for _ in range(1000))


def test_a_lost_marker_is_recognised_only_for_its_own_record():
    m = lost_marker(DriveState, 1234)
    assert lost_time(DriveState, m) == 1234
    assert lost_time(DriveCommand, m) is None
    with pytest.raises(RecordError):
        DriveState.unpack(m)


@pytest.fixture
def session():
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps([]))
    with zenoh.open(cfg) as s:
        yield s


def test_in_lockstep_a_lost_record_arrives_as_the_last_one_stamped_with_its_time(session):
    """The lockstep decision (docs/links.md): a lost record's content is lost, its time stamp is
    not. 30 % loss: every waited-for time stamp arrives, each lost one carrying the content of
    the last record that did."""
    prefix = "test/lockstep-loss"
    inbox = Inbox(session, prefix, DriveState, holds_lost=True)
    out = Outbox(session, prefix, DriveState, MessageFaults(0.3, 0.0, 3, 1), lockstep=True)
    out.wait_subscribed(5.0)
    previous = None
    held = 0
    for k in range(300):
        out.put(DriveState(k * 8000, float(k), 0.0, 100.0))
        rec = inbox.at(k * 8000, timeout=5.0)
        if rec.drum_angle != float(k):
            held += 1
            assert previous is not None and rec.drum_angle == previous.drum_angle
        previous = rec
    assert held == out.lost == inbox.lost and 60 < held < 120  # 30 % of 300: 90 +- 8 (1 sigma)
    assert inbox.rejected == 0


def test_without_the_loss_fault_a_lost_marker_is_refused(session):
    prefix = "test/no-loss"
    inbox = Inbox(session, prefix, DriveState)
    out = Outbox(session, prefix, DriveState)
    out.wait_subscribed(5.0)
    out._pub.put(lost_marker(DriveState, 8000))
    out.put(DriveState(16000, 1.0, 0.0, 100.0))
    assert inbox.next(5.0).time_usec == 16000
    assert inbox.rejected == 1 and inbox.lost == 0


def test_a_delayed_outbox_delivers_every_record_late_and_in_order(session):
    prefix = "test/delay"
    inbox = Inbox(session, prefix, DriveState)
    out = Outbox(session, prefix, DriveState, MessageFaults(0.0, 0.1, 1, 1), wall_delay=0.1)
    out.wait_subscribed(5.0)
    sent = time.monotonic()
    for k in range(20):
        out.put(DriveState(k, float(k), 0.0, 0.0))
    assert inbox.latest() is None  # nothing yet
    got = [inbox.next(5.0).time_usec for _ in range(20)]
    late = time.monotonic() - sent
    out.close()
    assert got == list(range(20)) and 0.1 <= late < 1.0


def test_an_anemometer_reading_may_come_from_the_hour_before_the_run():
    """The ground station's wind history is sent stamped before t = 0 (the gust estimate's
    window, at most an hour); no other record may be, and no reading from before that hour."""
    for t in (-60_000_000, -WIND_HISTORY_USEC):
        reading = Anemometer(t, 7.0)
        assert Anemometer.unpack(reading.pack()) == reading
    with pytest.raises(RecordError, match="negative"):
        Anemometer.unpack(Anemometer(-WIND_HISTORY_USEC - 1, 7.0).pack())
    with pytest.raises(RecordError, match="negative"):
        DriveState.unpack(DriveState(-1, 0.0, 0.0, 0.0).pack())
