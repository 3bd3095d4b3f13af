"""Who owns each tunable parameter on the vehicle, and how a ground tool's new value takes effect
(docs/links.md, "Parameters"; the owners: links/param_owners.py).

- The flight software's controller fields (``control``, ``tethered``): on the ground (disarmed) at
  once; armed, at the next mode entry, where the controllers re-initialise bumplessly anyway
  (:meth:`FlightSoftware.retune_at_next_mode`). A running controller is never rebuilt mid-flight.
- The schedule (every ``rate_hz``): read-only, it fixes the loop rates of the whole run.
- What the supervisor and the winch controller read (``supervisor``, ``low_force``,
  ``winch_control``, and the few ``control``/``tethered`` fields the supervisor's mission sends in
  its commands): forwarded to the supervisor (firmware_py/param_forwarding.py), which owns its copy
  of the tree and passes the winch's groups on to the winch controller. The vehicle's tree takes
  the value only once the supervisor has; the shared ``control``/``tethered`` fields then reach the
  flight software as above. Without a supervisor on its link the set is refused.
"""

from __future__ import annotations

from awe_core.params import Params
from firmware_py.flight_software import FlightSoftware
from firmware_py.param_forwarding import Settled, SupervisorParams
from links.param_names import ParamEntry
from links.param_owners import READ_BY_SUPERVISOR, SCHEDULE_FIELDS, Owner, forwarded, owner
from links.param_server import ParamServer, WriteAnswer

__all__ = ["READ_BY_SUPERVISOR", "SCHEDULE_FIELDS", "FlightParamWriter", "refusal"]

#: What the STATUSTEXT says when a new value takes effect later.
AT_NEXT_MODE = "applies at next mode change"
#: Without a supervisor link in this run (a flight software wired without one).
NO_SUPERVISOR_LINK = "no supervisor link"


def refusal(entry: ParamEntry, forwarding: SupervisorParams | None = None) -> str | None:
    """Why ``entry`` cannot be set over MAVLink now (None: it can, or it goes to the supervisor)."""
    if owner(entry) is Owner.SCHEDULE:
        return "read-only: sets the schedule"
    if forwarding is None:
        return NO_SUPERVISOR_LINK if forwarded(entry) else None
    waiting = forwarding.waiting(entry.group)
    if waiting is not None and waiting != entry:
        return f"busy, {waiting.param_id} pending"
    return None


class FlightParamWriter:
    """The vehicle's :data:`links.param_server.ParamWriter`: applies accepted values to the
    flight software, and forwards the supervisor's to it (``forwarding``; None: refused)."""

    def __init__(self, fsw: FlightSoftware, forwarding: SupervisorParams | None = None) -> None:
        self.fsw = fsw
        self.forwarding = forwarding

    def __call__(self, entry: ParamEntry, params: Params) -> WriteAnswer:
        why = refusal(entry, self.forwarding)
        if why is not None:
            return WriteAnswer(refused=why)
        if forwarded(entry):
            assert self.forwarding is not None
            value = getattr(getattr(params, entry.group), entry.field)
            why = self.forwarding.forward(entry, value)
            return WriteAnswer(refused=why) if why is not None else WriteAnswer(pending=True)
        return self._apply(params)

    def settle(self, settled: Settled, params: Params) -> WriteAnswer:
        """The supervisor answered a forwarded set; ``params``: the vehicle's tree with it."""
        if settled.refused is not None:
            return WriteAnswer(refused=settled.refused)
        answer = WriteAnswer()
        if owner(settled.entry) is Owner.SHARED:  # the flight software reads it too
            answer = self._apply(params)
        notes = [n for n in (settled.note, answer.note) if n is not None]
        return WriteAnswer(note="; ".join(notes) or None)

    def _apply(self, params: Params) -> WriteAnswer:
        if not self.fsw.armed:
            self.fsw.retune(params)
            return WriteAnswer()
        self.fsw.retune_at_next_mode(params)
        return WriteAnswer(note=AT_NEXT_MODE)


def vehicle_param_server(
    params: Params,
    fsw: FlightSoftware,
    system_id: int,
    component_id: int,
    forwarding: SupervisorParams | None = None,
) -> ParamServer:
    """The parameter server of the vehicle: ``params`` in force, owned as above."""
    return ParamServer(params, FlightParamWriter(fsw, forwarding), system_id, component_id)
