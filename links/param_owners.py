"""Who owns each MAVLink parameter (docs/links.md, "Parameters"): the table both ends of the
forwarding read, the vehicle (firmware_py/param_policy.py) and the supervisor
(groundstation/param_owner.py).

- FLIGHT: the flight software's controller fields (``control``, ``tethered``).
- SCHEDULE: every ``rate_hz``; read-only, the loop rates fix the timetable of the run.
- SHARED: the flight-software fields the supervisor's mission sends in its commands (the airspeed,
  the traction figure of eight): the supervisor takes them first, then the flight software.
- SUPERVISOR: the ``supervisor`` group, the supervisor's copy of the tree.
- WINCH: ``low_force`` and ``winch_control``: the supervisor's copy, forwarded to the winch
  controller over Zenoh (``winch/controller/params``, links/winch.py).
"""

from __future__ import annotations

from enum import Enum

from links.param_names import ParamEntry


class Owner(Enum):
    FLIGHT = "flight software"
    SCHEDULE = "schedule"
    SHARED = "supervisor and flight software"
    SUPERVISOR = "supervisor"
    WINCH = "winch controller"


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
#: The groups the winch controller reads.
WINCH_GROUPS = ("low_force", "winch_control")
#: The owners whose values the vehicle forwards to the supervisor.
FORWARDED = (Owner.SHARED, Owner.SUPERVISOR, Owner.WINCH)


def owner(entry: ParamEntry) -> Owner:
    """The owner of ``entry``."""
    if entry.field in SCHEDULE_FIELDS:
        return Owner.SCHEDULE
    if entry.key in READ_BY_SUPERVISOR:
        return Owner.SHARED
    if entry.group == "supervisor":
        return Owner.SUPERVISOR
    if entry.group in WINCH_GROUPS:
        return Owner.WINCH
    return Owner.FLIGHT


def forwarded(entry: ParamEntry) -> bool:
    """True when a set of ``entry`` goes on to the supervisor (it is the supervisor's to take)."""
    return owner(entry) in FORWARDED
