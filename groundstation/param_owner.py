"""The supervisor's copy of the parameter tree, and what it does with a ground tool's set that the
vehicle forwarded (docs/links.md, "Parameters"). Pure: the supervisor process moves the frames
(PARAM_SET in, PARAM_VALUE and STATUSTEXT out) and the winch record.

A set is taken when it is one of the supervisor's fields (links/param_owners.py: ``supervisor``,
``low_force``, ``winch_control`` and the shared ``control``/``tethered`` fields), passes the
tree's validation, the job takes parameters, and, for the winch's groups, the winch controller is
alive. The job (the mission) then applies it (``take_params``): idle at once; while a generation
runs, at the next phase change (``low_force`` and ``winch_control`` at once in the supervisor's
copy: only the slack gate reads ``low_force.extra_length``, and it must agree with the winch
controller, which takes ``low_force`` at once). The winch's groups go on to the winch controller
as a new revision of the ``WinchParams`` record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from awe_core.params import ConfigError, Params, with_field
from links.param_names import BY_ID, ParamEntry, decode_value
from links.param_owners import Owner, forwarded, owner

#: Notes for the operator (STATUSTEXT) when a value takes effect later.
AT_NEXT_WINCH_MODE = "applies at next winch mode change"


@runtime_checkable
class ParamJob(Protocol):
    """A job (mission) that takes new parameters while it runs."""

    def take_params(self, params: Params, key: str) -> str | None:
        """Take the tree ``params`` (``key`` changed); a note when it applies later."""
        ...


@dataclass(frozen=True)
class ParamAnswer:
    """The supervisor's answer to a set of ``entry``: ``value`` is in force in its copy after it
    (the old one when ``refused``), ``note`` says when it applies, ``winch``: the winch
    controller's groups changed (publish a new revision), ``changed``: the copy took a new
    value (False for a refusal and for a repeat of the value in force)."""

    entry: ParamEntry
    value: Any
    refused: str | None = None
    note: str | None = None
    winch: bool = False
    changed: bool = False


def value_of(params: Params, entry: ParamEntry) -> Any:
    return getattr(getattr(params, entry.group), entry.field)


class GroundParams:
    """The supervisor's tree in force (``params``) and the revision of its winch groups."""

    def __init__(self, params: Params) -> None:
        self.params = params
        self.revision = 0  # changes of low_force / winch_control (0: none, nothing to publish)

    def handle(
        self, param_id: str, wire: float, param_type: int, job: object, winch_alive: bool
    ) -> ParamAnswer | None:
        """A PARAM_SET's fields; None for an id that is no parameter (nothing to answer)."""
        entry = BY_ID.get(param_id.rstrip("\x00"))
        if entry is None:
            return None
        if param_type != entry.param_type:
            return ParamAnswer(entry, value_of(self.params, entry), refused="wrong type")
        return self.set(entry, decode_value(entry, wire), job, winch_alive)

    def set(self, entry: ParamEntry, value: Any, job: object, winch_alive: bool) -> ParamAnswer:
        """Take ``entry`` = ``value`` into the copy and the ``job``, or say why not."""
        current = value_of(self.params, entry)

        def refuse(why: str) -> ParamAnswer:
            return ParamAnswer(entry, current, refused=why)

        if not forwarded(entry):
            return refuse(f"not the supervisor's ({owner(entry).value})")
        if value == current:
            return ParamAnswer(entry, current)  # a repeat (a lost answer): nothing to apply
        if not isinstance(job, ParamJob):
            return refuse(f"job {getattr(job, 'name', '?')} takes none")
        is_winch = owner(entry) is Owner.WINCH
        if is_winch and not winch_alive:
            return refuse("winch controller lost")
        try:
            new = with_field(self.params, entry.key, value)
        except ConfigError as exc:
            return refuse(str(exc).removeprefix(f"{entry.key}: "))
        note = job.take_params(new, entry.key)
        self.params = new
        if is_winch:
            self.revision += 1
            note = AT_NEXT_WINCH_MODE if entry.group == "winch_control" else None
        return ParamAnswer(entry, value, note=note, winch=is_winch, changed=True)
