"""Long STATUSTEXT: MAVLink 2 chunks out, whole texts back (links/status_text.py), and the vehicle's
relay of a supervisor's long text to a ground tool in one numbering."""

from __future__ import annotations

import socket
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from links.status_text import TEXT_LENGTH, StatusTextAssembler, StatusTextChunker, text_chunks
from tools.closed_loop import ClosedLoop
from tools.stack.gcs_link import GroundToolLink
from tools.stack.testing import mavlink_client

SEVERITY = mavlink.MAV_SEVERITY_WARNING


def over_the_wire(msgs, system: int = 1, component: int = 1) -> list:
    """The messages as a receiver's pymavlink parses them."""
    sender = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    receiver = mavlink.MAVLink(None)
    return [receiver.parse_buffer(m.pack(sender))[0] for m in msgs]


def whole_texts(msgs, assembler: StatusTextAssembler | None = None) -> list[str]:
    assembler = assembler or StatusTextAssembler()
    return [t for m in msgs if (t := assembler.feed(m)) is not None]


def test_a_short_text_is_one_message_without_an_id():
    for text in ("Phase TRACTION (cycle 1)", "x" * TEXT_LENGTH):
        (m,) = over_the_wire(StatusTextChunker().messages(text, SEVERITY))
        assert (m.text, m.id, m.chunk_seq, m.severity) == (text, 0, 0, SEVERITY)


def test_a_long_text_goes_in_numbered_chunks_and_comes_back_whole():
    chunker = StatusTextChunker()
    text = "WC_MAX_FORCE: applies at next winch mode change (now: low force, 12 s)"
    first = over_the_wire(chunker.messages(text, SEVERITY))
    assert [m.chunk_seq for m in first] == [0, 1] and {m.id for m in first} == {1}
    assert "".join(m.text for m in first) == text and len(first[0].text) == TEXT_LENGTH
    assert whole_texts(first) == [text]
    second = over_the_wire(chunker.messages(text + "!", SEVERITY))
    assert {m.id for m in second} == {2}  # each long text its own id


def test_an_exact_multiple_of_50_ends_with_an_empty_chunk():
    """A chunk is the last when it is shorter than 50 (a NUL in the field): after 100 characters
    the receiver needs an empty one to know the text is complete."""
    text = "a" * TEXT_LENGTH + "b" * TEXT_LENGTH
    msgs = over_the_wire(StatusTextChunker().messages(text, SEVERITY))
    assert [len(m.text) for m in msgs] == [50, 50, 0]
    assert whole_texts(msgs) == [text]
    assert whole_texts(msgs[:2]) == []  # not complete without it


def test_chunks_are_cut_between_characters():
    assert text_chunks("é" * 30) == ["é".encode() * 25, "é".encode() * 5]
    assert all(len(p) <= TEXT_LENGTH for p in text_chunks("ab€" * 40))


def test_a_lost_chunk_drops_that_text_only():
    chunker = StatusTextChunker()
    long1 = "first " + "1" * 110  # three chunks
    long2 = "second " + "2" * 90
    a, b = (
        over_the_wire(chunker.messages(long1, SEVERITY)),
        over_the_wire(chunker.messages(long2, SEVERITY)),
    )
    assert whole_texts([a[0], a[2], *b]) == [long2]  # a[1] lost: long1 never comes out broken


def test_senders_are_kept_apart_even_with_the_same_id():
    """Two senders each number from 1: interleaved, both texts come back whole."""
    t1, t2 = "vehicle " + "v" * 60, "supervisor " + "s" * 60
    v = over_the_wire(StatusTextChunker().messages(t1, SEVERITY), component=1)
    s = over_the_wire(StatusTextChunker().messages(t2, SEVERITY), component=190)
    assert v[0].id == s[0].id == 1
    assert whole_texts([v[0], s[0], v[1], s[1]]) == [t1, t2]


def test_a_mavlink1_dialect_message_is_taken_as_one_text():
    """Without extensions pymavlink's ``m.id`` is 253 (the message id), not a chunk id."""
    from pymavlink.dialects.v10 import common as mavlink1

    sender, receiver = mavlink1.MAVLink(None, 1, 1), mavlink1.MAVLink(None)
    frame = mavlink1.MAVLink_statustext_message(SEVERITY, b"x" * TEXT_LENGTH).pack(sender)
    m = receiver.parse_buffer(frame)[0]
    assert m.id == 253 and StatusTextAssembler().feed(m) == "x" * TEXT_LENGTH


def test_the_vehicle_relays_a_supervisors_long_text_whole(tmp_path: Path):
    """The supervisor's chunks (its own ids) reach the tool as the vehicle's, in the vehicle's
    numbering, after the vehicle's own long text: both come back whole."""
    loop = ClosedLoop(load_params())
    for _ in range(8):
        loop.tick()
    client = mavlink_client(0)
    spare = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the API port: nobody reads
    spare.bind(("127.0.0.1", 0))
    ports = (client.port.getsockname()[1], spare.getsockname()[1])
    link = GroundToolLink(loop.flight, "127.0.0.1", ports, 1, 1, tmp_path / "ground.tlog")
    try:
        own = "Vehicle says: " + "o" * 60
        said = "SUP_TAKEOFF_ALT: applies at the next phase change (now TRACTION, cycle 2)"
        link.update(loop.flight.sample.time_usec)  # the tool's address is known from here on
        link.status(own, SEVERITY)
        for m in over_the_wire(StatusTextChunker().messages(said, SEVERITY), component=190):
            link.relay(m)
        link.update(loop.flight.sample.time_usec)
        texts, ids, assembler = [], set(), StatusTextAssembler()
        deadline = time.monotonic() + 5.0
        while len(texts) < 2 and time.monotonic() < deadline:
            m = client.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
            if m is not None:
                assert m.get_srcComponent() == 1
                ids.add(m.id)
                if (text := assembler.feed(m)) is not None:
                    texts.append(text)
        assert texts == [own, said]
        assert ids == {1, 2}  # the vehicle's numbering, not the supervisor's 1 again
    finally:
        link.close()
        spare.close()
        client.close()
