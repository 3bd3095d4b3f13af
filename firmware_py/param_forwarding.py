"""The vehicle's side of forwarding a ground tool's parameter set to the supervisor (docs/links.md,
"Parameters"). Pure: the flight-software process moves the frames.

A set of a supervisor, winch-controller or shared field (links/param_owners.py) that the tree's
validation accepted waits here. It travels to the supervisor as a PARAM_SET frame with every
telemetry bundle until the supervisor answers with a PARAM_VALUE of that parameter (PARAM_SET is
idempotent, so a repeat over a lossy link is harmless). The answer settles it:

- the PARAM_VALUE holds the value asked for: the supervisor took it, the vehicle's tree takes it
  too and the tools get the PARAM_VALUE with the new value;
- another value: the supervisor refused it (its STATUSTEXT says why), the tools get the old value;
- the supervisor is lost, or was never connected: refused, the old value stays.

So a tool is never told that a value is in force that the supervisor refused. At most one set per
group waits at a time: a group's cross-checks (``winch_control.min_force < max_force``) were
checked against the tree without the other waiting value, and two values of one field in flight
could not be told apart by their answers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from links.param_names import BY_ID, ParamEntry, decode_value

#: Why a set is refused when the supervisor cannot take it.
NOT_CONNECTED = "no supervisor connected, not set"
LOST = "supervisor lost, not set"


@dataclass(frozen=True)
class Settled:
    """A forwarded set the supervisor answered (``refused`` None: it took ``value``)."""

    entry: ParamEntry
    value: Any
    refused: str | None = None


class SupervisorParams:
    """The sets waiting for the supervisor, and the ones it answered."""

    def __init__(self, connected: Callable[[], bool]) -> None:
        """``connected``: whether the supervisor is heard on its link now."""
        self.connected = connected
        self._waiting: dict[str, tuple[ParamEntry, Any]] = {}  # group -> (entry, value)
        self._settled: list[Settled] = []

    def waiting(self, group: str) -> ParamEntry | None:
        """The parameter of ``group`` waiting for the supervisor (None: none)."""
        pending = self._waiting.get(group)
        return None if pending is None else pending[0]

    def forward(self, entry: ParamEntry, value: Any) -> str | None:
        """Send ``entry`` = ``value`` to the supervisor; the reason when it cannot go now."""
        if not self.connected():
            return NOT_CONNECTED
        pending = self._waiting.get(entry.group)
        if pending is not None and pending != (entry, value):
            return f"busy, {pending[0].param_id} pending"
        self._waiting[entry.group] = (entry, value)
        return None

    def to_send(self) -> list[tuple[ParamEntry, Any]]:
        """Every set still waiting: they go with this telemetry bundle."""
        return list(self._waiting.values())

    def on_value(self, param_id: str, wire: float) -> None:
        """The supervisor's PARAM_VALUE (``wire``: its param_value field)."""
        entry = BY_ID.get(param_id.rstrip("\x00"))
        if entry is None:
            return
        pending = self._waiting.get(entry.group)
        if pending is None or pending[0] != entry:
            return  # a copy of an answer already taken
        del self._waiting[entry.group]
        value = decode_value(entry, wire)
        asked = pending[1]
        refused = None if value == asked else f"the supervisor keeps {value}"
        self._settled.append(Settled(entry, asked, refused))

    def abandon(self, reason: str = LOST) -> None:
        """The supervisor is gone: every waiting set is refused."""
        for entry, value in self._waiting.values():
            self._settled.append(Settled(entry, value, reason))
        self._waiting.clear()

    def take_settled(self) -> list[Settled]:
        """The sets settled since the last call, oldest first."""
        out, self._settled = self._settled, []
        return out
