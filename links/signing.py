"""MAVLink 2 message signing on the vehicle's ground-tool links (docs/links.md, "Signing").

The key comes from a file (``stack.signing_key_file``). Two forms, as the tools use them:

- a passphrase: one line of printable ASCII without spaces; the key is its SHA-256 digest, as
  MAVProxy's ``signing setup`` / ``signing key PASSPHRASE`` derives it;
- the 32-byte key itself (binary), as ``mavutil.setup_signing(key)`` takes it.

pymavlink signs and checks (:class:`pymavlink.dialects.v20.common.MAVLinkSigning`): a link signs
what it sends with its own link id and a timestamp in 10 µs units since 2015-01-01 (the MAVLink
signing spec), and refuses every incoming frame that is unsigned, wrongly signed, or older than the
last one of its stream (link id, system, component). This module only sets that state up, keeps the
timestamp on the wall clock, and reads the counters.
"""

from __future__ import annotations

import hashlib
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

KEY_BYTES = 32
#: The signing epoch, 2015-01-01 00:00 UTC [s of Unix time].
EPOCH_2015 = 1420070400


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message is one line."""


def passphrase_key(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase: SHA-256 of its ASCII bytes (MAVProxy's convention)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def _passphrase(data: bytes) -> str | None:
    """The file's passphrase if it is one line of printable ASCII without spaces, else None."""
    text = data[:-1] if data.endswith(b"\n") else data
    text = text[:-1] if text.endswith(b"\r") else text
    if not text or any(not 0x21 <= b <= 0x7E for b in text):
        return None
    return text.decode("ascii")


def read_key(path: Path) -> bytes:
    """The signing key in ``path`` (a passphrase line, or 32 raw bytes); SigningKeyError if the
    file is missing, unreadable or neither."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"{path}: {exc.strerror or exc}") from None
    phrase = _passphrase(data)
    if phrase is not None:
        return passphrase_key(phrase)
    if len(data) == KEY_BYTES:
        return data
    raise SigningKeyError(
        f"{path}: neither a passphrase (one line of printable ASCII, no spaces) nor a "
        f"{KEY_BYTES}-byte key ({len(data)} bytes)"
    )


def loose_permissions(path: Path) -> bool:
    """True if others than the owner may read the key file (ssh would refuse such a key)."""
    return bool(path.stat().st_mode & 0o077)


def write_key_file(path: Path, passphrase: str | None = None, force: bool = False) -> str:
    """Write a passphrase key file readable by its owner only (mode 0600) and return the
    passphrase: ``passphrase``, or 32 random bytes in URL-safe base64 (256 bits)."""
    phrase = passphrase if passphrase is not None else secrets.token_urlsafe(KEY_BYTES)
    if _passphrase(phrase.encode("ascii", errors="replace")) != phrase:
        raise SigningKeyError("passphrase: printable ASCII without spaces")
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise SigningKeyError(f"{path}: exists (--force replaces it)") from None
    with os.fdopen(fd, "w", encoding="ascii") as f:
        os.fchmod(fd, 0o600)  # also when an existing file is replaced
        f.write(phrase + "\n")
    return phrase


def signing_timestamp(unix_time: float) -> int:
    """The signing timestamp of ``unix_time`` [s]: 10 µs units since 2015-01-01."""
    return int((max(unix_time, EPOCH_2015) - EPOCH_2015) * 100_000)


def _refuse_unsigned(mav: mavlink.MAVLink, msg_id: int) -> bool:
    """pymavlink's allow_unsigned_callback: nothing unsigned is accepted. Installing it makes
    pymavlink count every refusal in ``reject_count``."""
    return False


def _verify_before_stamping(mav: mavlink.MAVLink) -> None:
    """pymavlink 2.4.50 records a frame's timestamp for its stream before it checks the signature,
    so one forged frame stamped far ahead would make the genuine sender's frames "old" from then
    on. Put the stream's timestamp back when the check fails: only a good signature moves it, as
    the MAVLink C library does."""
    check = mav.check_signature
    streams = mav.signing.stream_timestamps

    def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        stream = (msgbuf[-13], src_system, src_component)  # (link id, system, component)
        before = streams.get(stream)
        if check(msgbuf, src_system, src_component):
            return True
        if before is None:
            streams.pop(stream, None)
        else:
            streams[stream] = before
        return False

    mav.check_signature = checked  # type: ignore[method-assign]


def enable_signing(mav: mavlink.MAVLink, key: bytes, link_id: int, unix_time: float) -> None:
    """Sign everything ``mav`` sends (link id ``link_id``, timestamp from ``unix_time``) and
    refuse every incoming frame without a good signature."""
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key: {len(key)} bytes, expected {KEY_BYTES}")
    s = mav.signing
    s.secret_key = key
    s.sign_outgoing = True
    s.link_id = link_id
    s.timestamp = signing_timestamp(unix_time)
    s.allow_unsigned_callback = _refuse_unsigned
    _verify_before_stamping(mav)


def keep_timestamp_current(mav: mavlink.MAVLink, unix_time: float) -> None:
    """Move the link's timestamp up to the clock: it only grows by one a frame, and a tool that
    joins accepts a new stream only if it is at most a minute behind its own (pymavlink)."""
    s = mav.signing
    s.timestamp = max(s.timestamp, signing_timestamp(unix_time))


@dataclass(frozen=True)
class SigningCounts:
    """What a link refused: frames without a signature, and frames whose signature did not check
    (wrong key, tampered, replayed or out-of-date timestamp)."""

    unsigned: int
    bad_signature: int

    @property
    def refused(self) -> int:
        return self.unsigned + self.bad_signature


def signing_counts(mav: mavlink.MAVLink) -> SigningCounts:
    """The link's refusals so far (pymavlink's counters: a bad signature is also a reject)."""
    s = mav.signing
    return SigningCounts(s.reject_count - s.badsig_count, s.badsig_count)
