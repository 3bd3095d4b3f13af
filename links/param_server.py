"""The vehicle's side of the MAVLink parameter protocol, as one pure object: MAVLink messages in,
the messages to broadcast back out (no sockets, no clock).

- PARAM_REQUEST_LIST: every PARAM_VALUE, each with param_count and its param_index.
- PARAM_REQUEST_READ: one PARAM_VALUE, by param_index, or by param_id when the index is -1. An
  unknown id or an index out of range gets no answer (the protocol's "does not exist": the tool
  times out; common.xml has no PARAM_ERROR yet).
- PARAM_SET: the value is checked by the tree's own validation (type, the field's bounds and
  choices, finite, the group's cross-checks) and by the owner of the parameter (read-only fields,
  flight state). Accepted: PARAM_VALUE with the new value. Refused, or a wrong param_type: the old
  value stays, PARAM_VALUE with it, and a STATUSTEXT saying why. The PARAM_VALUE is the
  acknowledgement either way. An unknown id gets a STATUSTEXT only. An owner in another process
  (the supervisor) answers later: the set is ``pending`` and :meth:`ParamServer.settle` gives the
  PARAM_VALUE once the owner has taken the value or refused it.

Names, types and the bytewise encoding of INT32 values: :mod:`links.param_names`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import ConfigError, Params, with_field
from links.param_names import BY_ID, PARAM_TABLE, ParamEntry, decode_value, encode_value
from links.status_text import StatusTextChunker

#: The messages this server answers.
PARAM_MESSAGES = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


@dataclass(frozen=True)
class WriteAnswer:
    """The owner's answer to a valid new value: ``refused`` with the reason, or accepted with an
    optional ``note`` for the operator (e.g. when it takes effect), or ``pending``: the owner
    answers later (:meth:`ParamServer.settle`), nothing goes out now."""

    refused: str | None = None
    note: str | None = None
    pending: bool = False


#: The owner of the parameters: (entry, tree with the new value) -> its answer. An accepting
#: owner has applied the tree (or scheduled it) by the time it returns.
ParamWriter = Callable[[ParamEntry, Params], WriteAnswer]


class ParamServer:
    def __init__(
        self, params: Params, writer: ParamWriter, system_id: int = 1, component_id: int = 1
    ) -> None:
        """``params``: the tree in force; ``writer``: the owner that applies accepted values."""
        self.params = params
        self.writer = writer
        self.system_id = system_id
        self.component_id = component_id
        #: numbers this server's long texts; the vehicle shares one among all its senders
        self.texts = StatusTextChunker()

    @property
    def count(self) -> int:
        return len(PARAM_TABLE)

    def value(self, entry: ParamEntry) -> object:
        """The tree's current value of ``entry``."""
        return getattr(getattr(self.params, entry.group), entry.field)

    def param_value(self, index: int) -> mavlink.MAVLink_param_value_message:
        """PARAM_VALUE of the parameter at ``index``."""
        e = PARAM_TABLE[index]
        return mavlink.MAVLink_param_value_message(
            e.param_id.encode(), encode_value(e, self.value(e)), e.param_type, self.count, index
        )

    def handle(self, m: mavlink.MAVLink_message) -> list[mavlink.MAVLink_message]:
        """The messages to broadcast for ``m`` ([] when it is not a parameter request for us)."""
        kind = m.get_type()
        if kind not in PARAM_MESSAGES or not self._for_us(m):
            return []
        if kind == "PARAM_REQUEST_LIST":
            return [self.param_value(i) for i in range(self.count)]
        if kind == "PARAM_REQUEST_READ":
            index = self._index(m.param_id) if m.param_index == -1 else m.param_index
            return [] if index is None or not 0 <= index < self.count else [self.param_value(index)]
        return self._set(m)

    def _for_us(self, m: mavlink.MAVLink_message) -> bool:
        return m.target_system in (0, self.system_id) and m.target_component in (
            0,
            self.component_id,
        )

    @staticmethod
    def _index(param_id: str | bytes) -> int | None:
        name = param_id.decode(errors="replace") if isinstance(param_id, bytes) else param_id
        entry = BY_ID.get(name.rstrip("\x00"))
        return None if entry is None else PARAM_TABLE.index(entry)

    def _set(self, m: mavlink.MAVLink_message) -> list[mavlink.MAVLink_message]:
        index = self._index(m.param_id)
        if index is None:
            name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("replace")
            return self._say(f"PARAM_SET: no parameter {name.rstrip(chr(0))}")
        entry = PARAM_TABLE[index]
        if m.param_type != entry.param_type:
            want = "INT32" if entry.param_type == mavlink.MAV_PARAM_TYPE_INT32 else "REAL32"
            return [self.param_value(index), *self._say(f"{entry.param_id}: type is {want}")]
        value = decode_value(entry, m.param_value)
        if value == self.value(entry):
            return [self.param_value(index)]  # unchanged: nothing to apply
        try:
            new = with_field(self.params, entry.key, value)
        except ConfigError as exc:
            reason = str(exc).removeprefix(f"{entry.key}: ")
            return [self.param_value(index), *self._say(f"{entry.param_id}: {reason}")]
        answer = self.writer(entry, new)
        if answer.pending:
            return []  # the PARAM_VALUE follows when the owner has answered
        return self._answer(index, new, answer)

    def settle(
        self, entry: ParamEntry, value: object, answer: Callable[[Params], WriteAnswer]
    ) -> list[mavlink.MAVLink_message]:
        """The messages to broadcast when the owner has answered a pending set of ``entry`` =
        ``value``: ``answer`` gets the tree with the value and says whether it is taken (and
        applies it). The value is validated again on the tree in force now (other groups may
        have changed meanwhile; its own group cannot: one pending set per group)."""
        index = PARAM_TABLE.index(entry)
        try:
            new = with_field(self.params, entry.key, value)
        except ConfigError as exc:
            reason = str(exc).removeprefix(f"{entry.key}: ")
            return [self.param_value(index), *self._say(f"{entry.param_id}: {reason}")]
        return self._answer(index, new, answer(new))

    def _answer(
        self, index: int, new: Params, answer: WriteAnswer
    ) -> list[mavlink.MAVLink_message]:
        entry = PARAM_TABLE[index]
        if answer.refused is not None:
            return [self.param_value(index), *self._say(f"{entry.param_id}: {answer.refused}")]
        self.params = new
        notes = (
            [] if answer.note is None else self._say(f"{entry.param_id}: {answer.note}", ok=True)
        )
        return [self.param_value(index), *notes]

    def _say(self, text: str, ok: bool = False) -> list[mavlink.MAVLink_message]:
        severity = mavlink.MAV_SEVERITY_INFO if ok else mavlink.MAV_SEVERITY_WARNING
        return self.texts.messages(text, severity)
