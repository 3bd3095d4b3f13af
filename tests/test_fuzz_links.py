"""Bad input on the MAVLink links, in-process: 100 000 random, truncated, corrupted and
well-formed-but-absurd frames (tools/stack/fuzzing.py) through a link endpoint over real UDP
sockets and through the vehicle's ground-tool handlers. Nothing raises, the link still answers
afterwards, and what it refused is counted."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from links.hil import actuators_from_message
from tools.closed_loop import ClosedLoop
from tools.stack.fuzzing import bad_frames, datagrams
from tools.stack.gcs_link import GroundToolLink
from tools.stack.mavlink_udp import MavlinkUdp

FRAMES = 100_000


def test_an_endpoint_drains_a_flood_counts_it_and_still_hears_its_peer():
    tool = MavlinkUdp(255, 190)
    link = MavlinkUdp(1, 1, peer=("127.0.0.1", tool.port))
    tool.peer = ("127.0.0.1", link.port)
    stranger = MavlinkUdp(1, 1, peer=("127.0.0.1", link.port))
    good = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for i, data in enumerate(datagrams(7, FRAMES)):
            sock.sendto(data, ("127.0.0.1", link.port))
            if i % 10 == 9:
                good += len(link.pending())
    good += len(link.pending())
    tool.send(tool.mav.ping_encode(1, 4242, 0, 0))
    time.sleep(0.05)
    assert [m.seq for m in link.pending() if m.get_type() == "PING"][-1:] == [4242]
    # three quarters of the frames are broken; a truncated frame swallows the next one of its
    # datagram, so one count may stand for two frames: at least two thirds of them are counted
    assert link.rejected > 0.5 * FRAMES and good > 0.1 * FRAMES  # well-formed ones get through
    # a link between two components hears nobody but its peer
    link.only_peer = True
    stranger.send(stranger.mav.ping_encode(1, 1, 0, 0))
    time.sleep(0.05)
    assert link.pending() == [] and link.foreign == 1
    for u in (tool, link, stranger):
        u.close()


def test_the_vehicle_handles_a_flood_of_bad_frames_and_still_answers(tmp_path: Path):
    loop = ClosedLoop(load_params())
    for _ in range(8):
        loop.tick()
    tools = GroundToolLink(loop.flight, "127.0.0.1", (1, 2), 1, 1, tmp_path / "ground.tlog")
    sent: list = []
    ep = tools.endpoints[0]
    ep.send = lambda *msgs: sent.extend(msgs)  # what the vehicle answers, kept for the checks
    tools.endpoints[1].send = lambda *msgs: None
    handled = 0
    for frame in bad_frames(11, FRAMES):
        for m in ep._parse(frame, ("127.0.0.1", 9)):
            tools._handle(ep, m)
            handled += 1
        if handled % 2000 == 0:
            tools.update(loop.flight.sample.time_usec)  # the streams, as every tick
    sent.clear()
    tools._handle(ep, mavlink.MAVLink_ping_message(5, 777, 0, 0))
    assert [m.seq for m in sent if m.get_type() == "PING"] == [777]
    assert ep.rejected > 0.5 * FRAMES and handled > 0.2 * FRAMES
    # the vehicle is where it was: on the pad, disarmed (no fuzz frame armed or moved it)
    assert loop.fsw.landed and not loop.fsw.armed
    tools.close()


def test_actuator_commands_that_are_not_numbers_or_out_of_range_are_refused():
    mav = mavlink.MAVLink(None, 1, 1)
    good = [0.5] * 4 + [0.1, -0.2, 0.0] + [0.0] * 9
    assert actuators_from_message(mav.hil_actuator_controls_encode(1, good, 128, 1)).armed
    for i, bad in ((0, math.nan), (1, 1.5), (2, -0.1), (4, math.inf), (6, -1.01)):
        controls = list(good)
        controls[i] = bad
        with pytest.raises(ValueError, match="out of range or not a number"):
            actuators_from_message(mav.hil_actuator_controls_encode(1, controls, 128, 1))


def test_bad_frames_are_reproducible_from_the_seed():
    assert list(bad_frames(3, 200)) == list(bad_frames(3, 200))
    assert list(bad_frames(3, 200)) != list(bad_frames(4, 200))
    assert np.mean([len(f) for f in bad_frames(3, 400)]) > 10
