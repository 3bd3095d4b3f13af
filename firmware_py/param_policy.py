"""Who owns each tunable parameter on the vehicle, and how a ground tool's new value takes effect
(docs/links.md, "Parameters").

- The flight software's controller fields (``control``, ``tethered``): on the ground (disarmed) at
  once; armed, at the next mode entry, where the controllers re-initialise bumplessly anyway
  (:meth:`FlightSoftware.retune_at_next_mode`). A running controller is never rebuilt mid-flight.
- The schedule (every ``rate_hz``): read-only, it fixes the loop rates of the whole run.
- What the supervisor and the winch controller read (``supervisor``, ``low_force``,
  ``winch_control``, and the few ``control``/``tethered`` fields the supervisor's mission sends in
  its commands): read-only over MAVLink for now. Those processes have their own copy of the tree,
  and a value changed on the vehicle alone would make the copies disagree; set them before the
  launch (``--set``, ``--config``).
"""

from __future__ import annotations

from awe_core.params import Params
from firmware_py.flight_software import FlightSoftware
from links.param_names import ParamEntry
from links.param_server import ParamServer, WriteAnswer

#: Groups the flight software owns.
FLIGHT_GROUPS = ("control", "tethered")
#: Fields that fix the schedule of the run.
SCHEDULE_FIELDS = ("rate_hz",)
#: Flight-software fields the supervisor's mission reads too (the airspeed it commands, the
#: traction figure of eight it sends with FLY_TETHERED_PATTERN).
READ_BY_SUPERVISOR = (
    "control.flight_speed",
    "tethered.target_azimuth",
    "tethered.target_elevation",
    "tethered.switch_azimuth",
)
#: What the STATUSTEXT says when a new value takes effect later.
AT_NEXT_MODE = "applies at next mode change"


def refusal(entry: ParamEntry) -> str | None:
    """Why ``entry`` cannot be set over MAVLink in this run (None: it can)."""
    if entry.field in SCHEDULE_FIELDS:
        return "read-only: sets the schedule"
    if entry.group not in FLIGHT_GROUPS or entry.key in READ_BY_SUPERVISOR:
        return "read-only: supervisor owns it"
    return None


class FlightParamWriter:
    """The vehicle's :data:`links.param_server.ParamWriter`: applies accepted values to the
    flight software."""

    def __init__(self, fsw: FlightSoftware) -> None:
        self.fsw = fsw

    def __call__(self, entry: ParamEntry, params: Params) -> WriteAnswer:
        why = refusal(entry)
        if why is not None:
            return WriteAnswer(refused=why)
        if not self.fsw.armed:
            self.fsw.retune(params)
            return WriteAnswer()
        self.fsw.retune_at_next_mode(params)
        return WriteAnswer(note=AT_NEXT_MODE)


def vehicle_param_server(
    params: Params, fsw: FlightSoftware, system_id: int, component_id: int
) -> ParamServer:
    """The parameter server of the vehicle: ``params`` in force, owned as above."""
    return ParamServer(params, FlightParamWriter(fsw), system_id, component_id)
