"""Bad Zenoh payloads into a running stack (``awe-sitl up``): 2000 on each of the six keys
(tools/stack/zenoh_fuzzing.py: random bytes, wrong size, version or type, NaN and out-of-range
fields, negative times, unknown modes, stray LOST markers), from a client of the stack's Zenoh
hub. Nothing crashes, every payload is refused and counted at its receiver ("zenoh: KEY N
rejected" in the logs, equal to what was sent), and the stack still works afterwards: it takes
off, and the winch reels out as it climbs. Meanwhile every TCP and UDP socket of its processes is
bound to loopback (the default ``stack.host``)."""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import zenoh
from pymavlink.dialects.v20 import common as mavlink

from links.winch import KEYS
from tools.stack.testing import command, receive, stop_launcher
from tools.stack.zenoh_fuzzing import SAMPLES, bad_payloads

PAYLOADS = 2000
#: Which process subscribes to which key (docs/links.md).
RECEIVER = {
    "winch/drive/state": "winch",
    "winch/drive/command": "sim",
    "winch/controller/report": "supervisor",
    "winch/controller/setpoint": "winch",
    "ground/anemometer": "supervisor",
    "sim/truth": "supervisor",
    "winch/controller/params": "winch",
}


def stack_prefix(session: zenoh.Session, timeout: float = 20.0) -> str:
    """The running stack's key prefix (``up`` adds a run token), from the simulator's liveliness
    token ``<prefix>/sim/alive``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in session.liveliness().get("awe/**", timeout=2.0):
            key = str(reply.ok.key_expr) if reply.ok is not None else ""
            if key.endswith("/sim/alive"):
                return key.removesuffix("/sim/alive")
        time.sleep(0.2)
    raise AssertionError("no stack on the Zenoh hub")


#: Loopback in /proc/net/{tcp,udp}[6] (little-endian hex): 127.0.0.1, ::1, ::ffff:127.0.0.1.
LOOPBACK_HEX = ("0100007F", "00000000000000000000000001000000", "0000000000000000FFFF00000100007F")


def child_pids(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (the launcher's components)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def bound_addresses(pids: list[int]) -> list[tuple[str, str]]:
    """(protocol, local address in hex) of every TCP and UDP socket the processes hold."""
    inodes = set()
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    found = []
    for proto in ("tcp", "udp", "tcp6", "udp6"):
        for line in Path(f"/proc/net/{proto}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                found.append((proto, fields[1].split(":")[0]))
    return found


def client_of(hub_port: int) -> zenoh.Config:
    """A Zenoh client of the stack's hub: the hub routes what it publishes to the other peers
    (as a peer, it would depend on gossip links to each of them)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("client"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{hub_port}"]))
    return cfg


def tether_length(gcs) -> float:
    return receive(gcs, "NAMED_VALUE_FLOAT", 10.0, where=lambda m: m.name == "TETHER_L").value


def test_bad_zenoh_payloads_are_refused_counted_and_the_stack_still_flies(awe_stack):
    gcs = awe_stack.client
    pids = child_pids(awe_stack.proc.pid)
    assert len(pids) == 4, pids
    sockets = bound_addresses(pids)
    assert len(sockets) >= 10, sockets  # 5 MAVLink endpoints, 4 Zenoh listeners, their links
    assert all(address in LOOPBACK_HEX for _, address in sockets), sockets
    with zenoh.open(client_of(awe_stack.ports.zenoh)) as session:
        prefix = stack_prefix(session)
        pubs = {
            record: session.declare_publisher(
                f"{prefix}/{KEYS[record.__name__]}",
                congestion_control=zenoh.CongestionControl.BLOCK,  # every payload is delivered
            )
            for record in SAMPLES
        }
        deadline = time.monotonic() + 30.0  # until the hub has routed the subscriptions
        while time.monotonic() < deadline:
            if all(pub.matching_status.matching for pub in pubs.values()):
                break
            time.sleep(0.05)
        for record, pub in pubs.items():
            assert pub.matching_status.matching, f"no subscriber on {record.__name__}"
            for i, data in enumerate(bad_payloads(record, 5, PAYLOADS)):
                pub.put(data)
                if i % 100 == 99:
                    time.sleep(0.01)  # ~10 000 payloads/s: the receivers keep up
            pub.undeclare()
        time.sleep(1.0)  # the last ones are decoded by the receivers' loops
    start = tether_length(gcs)
    assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    take_off = command(gcs, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, float("nan"))
    assert take_off == mavlink.MAV_RESULT_ACCEPTED
    deadline = time.monotonic() + 30.0
    while (length := tether_length(gcs)) < start + 2.0 and time.monotonic() < deadline:
        pass
    assert length >= start + 2.0, f"tether {start:.2f} m -> {length:.2f} m: no climb"
    assert awe_stack.proc.poll() is None, "the stack died"
    stop_launcher(awe_stack.proc)
    logs = {n: (awe_stack.out / "logs" / f"{n}.log").read_text() for n in set(RECEIVER.values())}
    assert not any("Traceback" in text for text in logs.values())
    for key, name in RECEIVER.items():
        counts = re.search(rf"zenoh: {key} (\d+) rejected (\d+) lost", logs[name])
        assert counts is not None, f"no count for {key} in {name}.log"
        assert (int(counts[1]), int(counts[2])) == (PAYLOADS, 0), key
