"""Bad input on every MAVLink link of a running stack (``awe-sitl up``): 20 000 random, truncated,
corrupted and well-formed-but-absurd frames (tools/stack/fuzzing.py) into each of the vehicle's
ground-station and API links, its supervisor link and the simulator's HIL port. Nothing crashes, the
vehicle keeps answering on the other ground-tool link, and it counts what it refused."""

from __future__ import annotations

import re
import socket
import time

import pytest

from tools.stack.fuzzing import datagrams
from tools.stack.mavlink_udp import MavlinkUdp
from tools.stack.testing import stop_launcher

#: per link; 100 000 passed the same checks (2026-12-14), but four such floods took over a minute
#: of both cores in CI next to the real-time tests, and the stacks starved
FRAMES = 20_000
PACE = 400  # datagrams per second, 20 frames each


def still_answers(tool: MavlinkUdp, seq: int, timeout: float = 20.0) -> None:
    """The vehicle answers a PING on ``tool``'s link (its loop is alive and draining). The tool
    first reads what queued while it was not reading: a full socket buffer (about a hundred
    datagrams, the kernel counts their overhead) would drop the answer."""
    while tool.pending():
        pass
    tool.send(tool.mav.ping_encode(int(time.time() * 1e6), seq, 0, 0))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msgs = tool.pending() or tool.recv(0.2)
        if any(m.get_type() == "PING" and m.seq == seq for m in msgs):
            return
    raise AssertionError(f"no answer to PING {seq} within {timeout} s")


def tool_on(port: int) -> MavlinkUdp:
    """A ground tool listening on ``port``, once it has heard the vehicle (its peer)."""
    tool = MavlinkUdp(255, 190, bind=("127.0.0.1", port))
    deadline = time.monotonic() + 20
    while tool.peer is None and time.monotonic() < deadline:
        tool.recv(0.5)
    assert tool.peer is not None, f"no vehicle on port {port}"
    return tool


def flood(target: tuple[str, int], seed: int, checker: MavlinkUdp) -> None:
    period = 1.0 / PACE
    next_send = time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for i, data in enumerate(datagrams(seed, FRAMES)):
            sock.sendto(data, target)
            next_send += period
            if (delay := next_send - time.monotonic()) > 0:
                time.sleep(delay)
            if i % 1000 == 999:
                still_answers(checker, 100 + i)


@pytest.mark.parametrize("link", ["gcs", "api", "supervisor", "hil"])
def test_a_flood_of_bad_frames_is_refused_and_counted(awe_stack, link):
    """The vehicle's answers to the flood go back on the flooded link, so the liveness checks use
    the other ground-tool link."""
    awe_stack.client.close()  # the fixture's client holds the GCS port: these tools replace it
    ports = awe_stack.ports
    gcs, api = tool_on(ports.gcs), tool_on(ports.api)
    try:
        checker = api if link == "gcs" else gcs
        targets = {"gcs": gcs.peer, "api": api.peer, "supervisor": ("127.0.0.1", ports.ground),
                   "hil": ("127.0.0.1", ports.hil)}  # fmt: skip
        still_answers(checker, 1)
        flood(targets[link], sum(map(ord, link)), checker)
        still_answers(checker, 2)
    finally:
        gcs.close()
        api.close()
    assert awe_stack.proc.poll() is None, "the stack died"
    stop_launcher(awe_stack.proc)
    logs = {n: (awe_stack.out / "logs" / f"{n}.log").read_text() for n in ("firmware", "sim")}
    assert not any("Traceback" in text for text in logs.values())
    name = "sim" if link == "hil" else "firmware"
    counts = re.search(rf"{link} (\d+) rejected (\d+) foreign", logs[name])
    assert counts is not None
    rejected, foreign = int(counts[1]), int(counts[2])
    if link in ("gcs", "api"):
        assert rejected > 0.5 * FRAMES  # three quarters are broken (see test_fuzz_links)
    else:  # links between components hear only their peer
        assert foreign == FRAMES // 20
