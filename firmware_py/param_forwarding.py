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

So a tool is never told that a value is in force that the supervisor refused. A supervisor that
connects again (a restart starts from the launch tree) is sent every forwarded value that differs
from the launch tree (:meth:`SupervisorParams.resync`); where it keeps its own, the vehicle takes
that and tells the tools. At most one set per
group waits at a time: a group's cross-checks (``winch_control.min_force < max_force``) were
checked against the tree without the other waiting value, and two values of one field in flight
could not be told apart by their answers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from awe_core.params import Params
from links.param_names import BY_ID, PARAM_TABLE, ParamEntry, decode_value
from links.param_owners import forwarded

#: Why a set is refused when the supervisor cannot take it.
NOT_CONNECTED = "no supervisor connected, not set"
LOST = "supervisor lost, not set"


@dataclass(frozen=True)
class Settled:
    """A forwarded set the supervisor answered (``refused`` None: it took ``value``). ``note``:
    what to tell the tools besides (a restarted supervisor that kept its own value)."""

    entry: ParamEntry
    value: Any
    refused: str | None = None
    note: str | None = None


@dataclass(frozen=True)
class _Set:
    entry: ParamEntry
    value: Any
    resync: bool = False  # the vehicle's value for a (re)connected supervisor, not a tool's set


def differing(launch: Params, now: Params) -> list[tuple[ParamEntry, Any]]:
    """The forwarded parameters whose value in ``now`` differs from ``launch`` (the tree every
    process started with): what a restarted supervisor does not know."""
    out = []
    for e in PARAM_TABLE:
        if forwarded(e):
            value = getattr(getattr(now, e.group), e.field)
            if value != getattr(getattr(launch, e.group), e.field):
                out.append((e, value))
    return out


class SupervisorParams:
    """The sets waiting for the supervisor, and the ones it answered."""

    def __init__(self, connected: Callable[[], bool]) -> None:
        """``connected``: whether the supervisor is heard on its link now."""
        self.connected = connected
        self._waiting: dict[str, _Set] = {}  # group -> the set waiting for an answer
        self._backlog: list[_Set] = []  # resync sets whose group is busy, oldest first
        self._settled: list[Settled] = []

    def waiting(self, group: str) -> ParamEntry | None:
        """The parameter of ``group`` waiting for the supervisor (None: none)."""
        pending = self._waiting.get(group)
        return None if pending is None else pending.entry

    def forward(self, entry: ParamEntry, value: Any) -> str | None:
        """Send ``entry`` = ``value`` to the supervisor; the reason when it cannot go now."""
        if not self.connected():
            return NOT_CONNECTED
        pending = self._waiting.get(entry.group)
        if pending is not None and pending != _Set(entry, value):
            return f"busy, {pending.entry.param_id} pending"
        self._waiting[entry.group] = _Set(entry, value)
        return None

    def resync(self, values: list[tuple[ParamEntry, Any]]) -> None:
        """A supervisor (re)connected: send it the vehicle's ``values`` (:func:`differing`), one
        per group at a time. Taken: nothing to tell. Kept its own: the vehicle takes that."""
        for entry, value in values:
            self._backlog.append(_Set(entry, value, resync=True))
        self._next_from_backlog()

    def _next_from_backlog(self) -> None:
        left = []
        for s in self._backlog:
            if s.entry.group in self._waiting:
                left.append(s)
            else:
                self._waiting[s.entry.group] = s
        self._backlog = left

    def to_send(self) -> list[tuple[ParamEntry, Any]]:
        """Every set still waiting: they go with this telemetry bundle."""
        return [(s.entry, s.value) for s in self._waiting.values()]

    def on_value(self, param_id: str, wire: float) -> None:
        """The supervisor's PARAM_VALUE (``wire``: its param_value field)."""
        entry = BY_ID.get(param_id.rstrip("\x00"))
        if entry is None:
            return
        pending = self._waiting.get(entry.group)
        if pending is None or pending.entry != entry:
            return  # a copy of an answer already taken
        del self._waiting[entry.group]
        value = decode_value(entry, wire)
        if pending.resync:
            if value != pending.value:  # the supervisor's copy wins: it is what flies
                note = f"supervisor kept {value}"
                self._settled.append(Settled(entry, value, note=note))
        elif value == pending.value:
            self._settled.append(Settled(entry, value))
        else:
            self._settled.append(Settled(entry, pending.value, f"the supervisor keeps {value}"))
        self._next_from_backlog()

    def abandon(self, reason: str = LOST) -> None:
        """The supervisor is gone: every waiting set of a tool is refused (a resync is dropped:
        the next connection sends it again)."""
        for s in self._waiting.values():
            if not s.resync:
                self._settled.append(Settled(s.entry, s.value, reason))
        self._waiting.clear()
        self._backlog.clear()

    def take_settled(self) -> list[Settled]:
        """The sets settled since the last call, oldest first."""
        out, self._settled = self._settled, []
        return out
