"""STATUSTEXT beyond its 50 characters: MAVLink 2 splits a long text into chunks that share an
``id`` (> 0) and count up in ``chunk_seq``; a chunk shorter than 50 bytes (a NUL in the field)
is the last one. QGroundControl, MAVProxy and MAVSDK put the chunks back together; a tool that
does not shows each chunk as a line. (pymavlink reads the field as ASCII: keep the texts ASCII.)

Pure: :class:`StatusTextChunker` only numbers a sender's long texts, :class:`StatusTextAssembler`
only keeps the chunks it was fed.
"""

from __future__ import annotations

from collections import OrderedDict

from pymavlink.dialects.v20 import common as mavlink

#: Bytes of text one STATUSTEXT holds.
TEXT_LENGTH = 50
#: Long texts whose chunks an assembler keeps at once (the oldest unfinished one is dropped).
MAX_PENDING = 16


def text_chunks(text: str) -> list[bytes]:
    """UTF-8 pieces of ``text`` of at most TEXT_LENGTH bytes, cut between characters; a text of
    an exact multiple of TEXT_LENGTH bytes ends with an empty piece (its NUL ends the text)."""
    pieces, piece = [], b""
    for char in text:
        raw = char.encode()
        if len(piece) + len(raw) > TEXT_LENGTH:
            pieces.append(piece)
            piece = b""
        piece += raw
    pieces.append(piece)
    if len(pieces) > 1 and len(pieces[-1]) == TEXT_LENGTH:
        pieces.append(b"")
    return pieces


class StatusTextChunker:
    """The STATUSTEXT messages of one sender's texts: a short text in one message (id 0), a long
    one in chunks under the sender's next id (1..65535, then round again)."""

    def __init__(self) -> None:
        self._id = 0

    def messages(self, text: str, severity: int) -> list[mavlink.MAVLink_statustext_message]:
        pieces = text_chunks(text)
        if len(pieces) == 1:
            return [mavlink.MAVLink_statustext_message(severity, pieces[0], 0, 0)]
        self._id = self._id % 65535 + 1
        return [
            mavlink.MAVLink_statustext_message(severity, piece, self._id, seq)
            for seq, piece in enumerate(pieces)
        ]


class StatusTextAssembler:
    """Whole texts from received STATUSTEXT messages: a single one at once, a chunked one when its
    last chunk has come (chunks are kept per sender and id; a missing chunk drops the text)."""

    def __init__(self) -> None:
        self._pending: OrderedDict[tuple[int, int, int], list[str]] = OrderedDict()

    def feed(self, m: mavlink.MAVLink_statustext_message) -> str | None:
        """The whole text ``m`` completes, or None while chunks are missing."""
        text = m.text
        if not hasattr(m, "chunk_seq"):  # no extensions (MAVLink 1 dialect): ``id`` is 253, the
            return text  # message's own id
        chunk_id, seq = m.id, m.chunk_seq
        if chunk_id == 0:
            return text
        last = len(text) < TEXT_LENGTH  # pymavlink gives one character per byte
        key = (m.get_srcSystem(), m.get_srcComponent(), chunk_id)
        if seq == 0:
            self._pending.pop(key, None)
            pieces = self._pending[key] = []
            while len(self._pending) > MAX_PENDING:
                self._pending.popitem(last=False)
        else:
            pieces = self._pending.get(key)
            if pieces is None or len(pieces) != seq:  # its start or a chunk between was lost
                self._pending.pop(key, None)
                return None
        pieces.append(text)
        if not last:
            return None
        del self._pending[key]
        return "".join(pieces)
