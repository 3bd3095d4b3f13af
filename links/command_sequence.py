"""Reliable, in-order delivery of commands over a lossy link: each command carries a sequence
number, the sender repeats every command until the receiver acknowledges that number, and the
receiver executes each number once and in order (docs/links.md, "Commands over a lossy link").
The supervisor sends its ``AWE_FLIGHT_COMMAND``s to the vehicle this way, and the vehicle the
operator's power-generation requests to the supervisor.

The number travels in COMMAND_LONG param7 (no action uses it; NaN: an unnumbered command, executed
every time it arrives, as a script's), and comes back in COMMAND_ACK.result_param2. The sender
repeats all its unacknowledged commands together, oldest first, in one datagram: a command is
never executed after a newer one, since the newer one travels with it (or it was acknowledged, so
executed, before). Pure: the processes move the messages.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from links.ground import sequence_number


class Command(Protocol):
    """A command that codes itself as COMMAND_LONG param1..param7 (links.ground.DroneCommand,
    links.ground.OperatorRequest)."""

    def params(self) -> list[float]: ...


#: COMMAND_LONG param index (0-based) of the sequence number.
SEQUENCE_PARAM = 6
#: Results the vehicle remembers, to acknowledge a repeat with the result it gave.
REMEMBERED = 256


def numbered_params(command: Command, seq: int) -> list[float]:
    """COMMAND_LONG param1..param7 of ``command`` with its sequence number in param7."""
    params = command.params()
    params[SEQUENCE_PARAM] = float(seq)
    return params


def sequence_of(params: list[float] | tuple[float, ...]) -> int | None:
    """The sequence number of a command's params (None: unnumbered or not a valid number)."""
    return sequence_number(params[SEQUENCE_PARAM])


@dataclass
class CommandSender:
    """The sending side: numbers its commands and repeats the unacknowledged ones."""

    next_seq: int = 1
    sent: int = 0  # commands issued
    repeats: int = 0  # transmissions after the first

    def __post_init__(self) -> None:
        self._pending: OrderedDict[int, Any] = OrderedDict()
        self._transmitted: set[int] = set()
        self.results: dict[int, int] = {}  # seq -> MAV_RESULT of the acknowledged commands

    def to_send(self, new: list[Any]) -> list[tuple[int, Any]]:
        """Number the commands ``new`` of this instant; every command to transmit now (the
        unacknowledged ones first, then the new ones), with its number."""
        for cmd in new:
            self._pending[self.next_seq] = cmd
            self.next_seq += 1
            self.sent += 1
        out = list(self._pending.items())
        self.repeats += sum(1 for seq, _ in out if seq in self._transmitted)
        self._transmitted.update(seq for seq, _ in out)
        return out

    def on_ack(self, seq: int, result: int) -> bool:
        """The receiver acknowledged command ``seq``; False if it was not waiting (a copy)."""
        if self._pending.pop(seq, None) is None:
            return False
        self.results[seq] = result
        self._transmitted.discard(seq)
        return True

    @property
    def unacknowledged(self) -> int:
        return len(self._pending)


@dataclass
class CommandReceiver:
    """The receiving side: executes each numbered command once and in order."""

    last_executed: int = 0
    executed: int = 0
    repeats: int = 0  # numbered commands that arrived again (acknowledged, not executed)

    def __post_init__(self) -> None:
        self._results: OrderedDict[int, int] = OrderedDict()

    def check(self, seq: int | None) -> int | None:
        """None: execute the command now (then :meth:`done`); else the MAV_RESULT to acknowledge
        it with, without executing it: the result it got, for a repeat, or FAILED for a number
        older than the last executed one that was never seen (executing it would undo newer
        commands; the sender never sends one, see the module's docstring)."""
        if seq is None or seq > self.last_executed:
            return None
        self.repeats += 1
        return self._results.get(seq, mavlink.MAV_RESULT_FAILED)

    def done(self, seq: int | None, result: int) -> None:
        """Command ``seq`` was executed with ``result``."""
        self.executed += 1
        if seq is None:
            return
        self.last_executed = seq
        self._results[seq] = result
        while len(self._results) > REMEMBERED:
            self._results.popitem(last=False)
