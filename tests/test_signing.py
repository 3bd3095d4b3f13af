"""MAVLink 2 signing on the ground-tool links (links/signing.py, tools/stack/gcs_link.py): the
vehicle's link object in-process, over real UDP sockets, against a pymavlink client that signs
with ``setup_signing`` as a user would. With signing on, an unsigned COMMAND_LONG is refused
and counted, a wrongly signed or replayed one too, and a signed one is accepted."""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from links.signing import (
    SigningKeyError,
    passphrase_key,
    read_key,
    signing_timestamp,
    write_key_file,
)
from tools.closed_loop import ClosedLoop
from tools.stack.gcs_link import GroundToolLink
from tools.stack.testing import mavlink_client

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


class Vehicle:
    """The in-process vehicle (on the pad, disarmed) and its ground-tool links."""

    def __init__(self, tmp_path: Path, key: bytes | None, gcs_port: int) -> None:
        self.loop = ClosedLoop(load_params())
        for _ in range(8):
            self.loop.tick()
        spare = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the API port: nobody reads
        spare.bind(("127.0.0.1", 0))
        self.spare = spare
        ports = (gcs_port, spare.getsockname()[1])
        self.link = GroundToolLink(
            self.loop.flight, "127.0.0.1", ports, 1, 1, tmp_path / "ground.tlog", signing_key=key
        )

    def serve(self, conn, kind: str, timeout: float = 2.0, where=lambda m: True):
        """Let the vehicle work until ``conn`` has a ``kind`` message (None after ``timeout``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.loop.advance()
            self.link.update(self.loop.flight.sample.time_usec)
            while (m := conn.recv_match(blocking=False)) is not None:
                if m.get_type() == kind and where(m):
                    return m
            time.sleep(0.002)
        return None

    def close(self) -> None:
        self.link.close()
        self.spare.close()


def raw_command(sender: mavlink.MAVLink, cmd: int, *params: float) -> bytes:
    """A COMMAND_LONG frame to the vehicle, packed (and signed, if ``sender`` signs) by pymavlink."""
    p = list(params) + [0.0] * (7 - len(params))
    return sender.command_long_encode(1, 1, cmd, 0, *p).pack(sender)


@pytest.fixture
def signed_vehicle(tmp_path: Path):
    key_file = tmp_path / "key"
    write_key_file(key_file, "correct-horse-battery-staple")
    client = mavlink_client(0)  # an ephemeral port, where the vehicle's GCS link sends
    port = client.port.getsockname()[1]
    vehicle = Vehicle(tmp_path, read_key(key_file), port)
    try:
        yield vehicle, client
    finally:
        vehicle.close()
        client.close()


def test_unsigned_and_badly_signed_commands_are_refused_and_a_signed_one_is_accepted(
    signed_vehicle,
):
    vehicle, tool = signed_vehicle
    key = passphrase_key("correct-horse-battery-staple")  # what MAVProxy's `signing key` makes
    hb = vehicle.serve(tool, "HEARTBEAT")
    assert hb is not None
    assert hb.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED  # the vehicle signs
    peer = ("127.0.0.1", vehicle.link.endpoints[0].port)  # where the vehicle sends from
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        # an unsigned ARM: no answer, still disarmed, counted
        raw.sendto(raw_command(mavlink.MAVLink(None, 255, 190), ARM, 1), peer)
        said = vehicle.serve(tool, "STATUSTEXT", where=lambda m: "Signing" in m.text)
        assert said is not None and said.text == "Signing: 1 unsigned/bad refused"
        # signed with another key
        stranger = mavlink.MAVLink(None, 255, 190)
        stranger.signing.secret_key, stranger.signing.sign_outgoing = b"\x01" * 32, True
        stranger.signing.timestamp = signing_timestamp(time.time())
        raw.sendto(raw_command(stranger, ARM, 1), peer)
        # no answer, and the next report waits SIGNING_REPORT_PERIOD (5 s)
        assert (
            vehicle.serve(tool, "STATUSTEXT", timeout=0.5, where=lambda m: "Sig" in m.text) is None
        )
        assert not vehicle.loop.fsw.armed
        status = vehicle.serve(tool, "SYS_STATUS", timeout=3.0)
        assert status is not None and status.errors_count1 == 2
        assert vehicle.link.signing_summary() == (
            "signing: gcs 1 unsigned 1 bad signature, api 0 unsigned 0 bad signature"
        )
        # signed as pymavlink's users do: accepted, and the answer checks with the key
        tool.setup_signing(key, sign_outgoing=True, link_id=7)
        tool.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = vehicle.serve(tool, "COMMAND_ACK", where=lambda m: m.command == ARM)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.get_signed()  # pymavlink checked the vehicle's signature with the key
        assert vehicle.loop.fsw.armed
        # a recorded signed DISARM, played back: refused the second time (old timestamp)
        frame = raw_command(tool.mav, ARM, 0)
        for _ in range(2):
            raw.sendto(frame, peer)
        disarms = []
        while (ack := vehicle.serve(tool, "COMMAND_ACK", timeout=0.5)) is not None:
            disarms.append(ack.result)
        assert disarms == [mavlink.MAV_RESULT_ACCEPTED]
    assert vehicle.link.signing_summary() == (
        "signing: gcs 1 unsigned 2 bad signature, api 0 unsigned 0 bad signature"
    )


def test_a_forged_frame_stamped_ahead_does_not_lock_out_the_genuine_sender(signed_vehicle):
    """A frame with the sender's ids and link id, a timestamp far ahead and a wrong signature:
    pymavlink records its timestamp before checking the signature, so the sender's next frames
    would be refused as old. The link puts the timestamp back."""
    vehicle, tool = signed_vehicle
    key = passphrase_key("correct-horse-battery-staple")
    assert vehicle.serve(tool, "HEARTBEAT") is not None
    tool.setup_signing(key, sign_outgoing=True, link_id=3)
    frame = bytearray(raw_command(tool.mav, mavlink.MAV_CMD_REQUEST_MESSAGE, 148))
    frame[-12:-6] = struct.pack("<Q", 1 << 47)[:6]  # 44 years ahead; the signature no longer fits
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.sendto(bytes(frame), ("127.0.0.1", vehicle.link.endpoints[0].port))
    assert vehicle.serve(tool, "AUTOPILOT_VERSION", timeout=0.5) is None
    tool.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    assert vehicle.serve(tool, "AUTOPILOT_VERSION") is not None


def test_without_a_key_unsigned_commands_are_served(tmp_path: Path):
    client = mavlink_client(0)
    vehicle = Vehicle(tmp_path, None, client.port.getsockname()[1])
    try:
        hb = vehicle.serve(client, "HEARTBEAT")
        assert hb is not None and not hb.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED
        client.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = vehicle.serve(client, "COMMAND_ACK")
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert vehicle.link.signing_summary() is None
    finally:
        vehicle.close()
        client.close()


def test_key_files_passphrase_or_raw_bytes(tmp_path: Path):
    made = tmp_path / "made"
    phrase = write_key_file(made)
    assert made.stat().st_mode & 0o777 == 0o600
    assert len(phrase) == 43 and read_key(made) == passphrase_key(phrase)
    with pytest.raises(SigningKeyError, match="exists"):
        write_key_file(made)
    raw = tmp_path / "raw"
    raw.write_bytes(bytes(range(32)))
    assert read_key(raw) == bytes(range(32))
    for bad in (b"", b"two words\n", bytes(31), b"\xff" * 40):
        (tmp_path / "bad").write_bytes(bad)
        with pytest.raises(SigningKeyError):
            read_key(tmp_path / "bad")
    with pytest.raises(SigningKeyError, match="No such file"):
        read_key(tmp_path / "missing")


def test_a_bad_key_file_ends_the_command_with_one_line(tmp_path: Path, capsys):
    from tools.cli import main

    (tmp_path / "bad").write_text("two words\n")
    assert main(["up", "--set", f"stack.signing_key_file={tmp_path / 'bad'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("awe-sitl: error: stack.signing_key_file:") and "\n" not in err
    assert main(["keygen", str(tmp_path / "k")]) == 0
    assert main(["keygen", str(tmp_path / "k")]) == 2  # never overwritten without --force
