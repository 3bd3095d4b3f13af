"""The vehicle's side of the MAVLink mission protocol (MISSION_INT): upload, download, clear, set
current, and the MISSION_CURRENT it streams. Pure: it takes the tools' messages with the time and
the channel they came on, and returns the replies, each with the channel to send it on (None: every
channel); the link only moves them.

Follows mavlink.io's mission protocol and PX4 where the protocol leaves a choice:

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT for each seq -> MISSION_ITEM_INT (or the legacy
  MISSION_ITEM) -> MISSION_ACK. An item request unanswered for ITEM_TIMEOUT is sent again, until
  no expected item has come for UPLOAD_TIMEOUT (PX4's retry and protocol timeouts); then the upload
  is cancelled (MISSION_ACK OPERATION_CANCELLED). An item out of
  sequence is dropped and the expected one asked for again; one past the announced count ends the
  upload with INVALID_SEQUENCE. Any error ends the upload and keeps the old mission. A resent last
  item (the tool missed our ACK) gets the ACK again. MISSION_COUNT 0 clears.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> items on request (MISSION_REQUEST_INT, or the
  legacy MISSION_REQUEST, answered with MISSION_ITEM_INT as the protocol says) -> the tool's
  MISSION_ACK. The tool drives it; a silent tool is forgotten after DOWNLOAD_TIMEOUT.
- Fence and rally: none stored. Download answers count 0, clear is accepted, upload is refused
  with MAV_MISSION_UNSUPPORTED (QGroundControl downloads all three types on connecting).
- While the mission is being flown (Mission mode), upload and clear are refused with
  MAV_MISSION_DENIED: pause it first (Hold). PX4 would take the new mission and fly it; here the
  current item may be a power generation flown by the supervisor, which a new plan cannot replace.
- Set current: MISSION_SET_CURRENT (answered by MISSION_CURRENT, or STATUSTEXT if the seq is
  invalid) and MAV_CMD_DO_SET_MISSION_CURRENT (COMMAND_ACK).

Timing is the caller's clock in seconds (the link passes the wall clock: the tools' own timeouts
run on it, whatever the simulation's speed).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from firmware_py.mission_items import MissionItem, check_item
from links.status_text import StatusTextChunker

ITEM_TIMEOUT = 0.25  # s before an item request is sent again (mavlink.io: mission items; PX4)
DEFAULT_TIMEOUT = 1.5  # s (mavlink.io: other messages)
MAX_RETRIES = 5
DOWNLOAD_TIMEOUT = MAX_RETRIES * DEFAULT_TIMEOUT  # s a tool may be silent during its download
#: s without the expected item before an upload is cancelled (PX4's mission protocol timeout: a
#: tool on a loaded machine, MAVProxy among them, may take well over a second per item)
UPLOAD_TIMEOUT = 5.0
MAX_ITEMS = 500

Outgoing = tuple[Hashable | None, mavlink.MAVLink_message]  # (channel, message); None: every one
Answer = tuple[int, str | None]  # MAV_RESULT, text for STATUSTEXT

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
_OTHER_TYPES = (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY)
#: MISSION_CURRENT.mission_mode
IN_MISSION_MODE = 1
SUSPENDED = 2


@dataclass
class MissionPlan:
    """The stored mission and its progress, shared by the protocol (which replaces the items and
    sets the current one) and the mission runner (which flies them and moves on)."""

    items: tuple[MissionItem, ...] = ()
    current: int = 0
    mode_active: bool = False  # Mission mode is on (flying, or waiting for arming)
    started: bool = False  # an item has been begun since the upload
    complete: bool = False

    def replace(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self.current = 0
        self.started = self.complete = False

    @property
    def state(self) -> int:
        """MISSION_CURRENT.mission_state (MISSION_STATE)."""
        if not self.items:
            return mavlink.MISSION_STATE_NO_MISSION
        if self.complete:
            return mavlink.MISSION_STATE_COMPLETE
        if self.started:
            return (
                mavlink.MISSION_STATE_ACTIVE if self.mode_active else mavlink.MISSION_STATE_PAUSED
            )
        return mavlink.MISSION_STATE_NOT_STARTED


@dataclass
class _Transfer:
    upload: bool  # False: download
    partner: tuple[int, int]  # system, component
    channel: Hashable
    count: int
    mission_type: int = MISSION
    received: list[MissionItem] = field(default_factory=list)  # upload
    sent_at: float = 0.0  # upload: time of the last item request
    progress_at: float = 0.0  # upload: time of the count or of the last expected item
    heard_at: float = 0.0  # time of the partner's last message


class MissionProtocol:
    def __init__(self, plan: MissionPlan, system_id: int, component_id: int,
                 generation_available: bool) -> None:  # fmt: skip
        self.plan = plan
        self.system_id = system_id
        self.component_id = component_id
        self.generation_available = generation_available
        self.transfer: _Transfer | None = None
        # the partner and item count of the last upload accepted, to ACK a resent last item again
        self._last_upload: tuple[tuple[int, int], int] | None = None
        #: numbers the long texts; the vehicle shares one among all its senders
        self.texts = StatusTextChunker()

    # --- messages -------------------------------------------------------------------------------

    def handle(self, m: mavlink.MAVLink_message, channel: Hashable, now: float) -> list[Outgoing]:
        """Answer one mission-protocol message (others and those for another vehicle: [])."""
        if not self._for_us(m):
            return []
        kind = m.get_type()
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", MISSION)
        t = self.transfer
        if t is not None and t.partner == partner:
            t.heard_at = now
        if kind == "MISSION_COUNT":
            return self._count(partner, channel, m.count, mtype, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(partner, channel, m, now)
        if kind == "MISSION_REQUEST_LIST":
            return self._request_list(partner, channel, mtype, now)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._request(partner, channel, m.seq, mtype)
        if kind == "MISSION_ACK":
            if t is not None and t.partner == partner and (not t.upload or m.type != 0):
                self.transfer = None  # download done, or the tool cancelled its upload
            return []
        if kind == "MISSION_CLEAR_ALL":
            return self._clear(partner, channel, mtype)
        if kind == "MISSION_SET_CURRENT":
            result, text = self.set_current(m.seq)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return [(None, self.mission_current())]
            return self._say(None, text or "")
        return []

    def update(self, now: float) -> list[Outgoing]:
        """Timeouts: ask again for an upload's item, cancel an upload that made no progress for
        UPLOAD_TIMEOUT, forget a download whose tool went silent."""
        t = self.transfer
        if t is None:
            return []
        if not t.upload:
            if now - t.heard_at > DOWNLOAD_TIMEOUT:
                self.transfer = None
            return []
        if now - t.sent_at <= ITEM_TIMEOUT:
            return []
        if now - t.progress_at > UPLOAD_TIMEOUT:
            self.transfer = None
            return [
                (t.channel, self._ack(t.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED)),
                *self._say(t.channel, "Mission upload timed out"),
            ]
        return [(t.channel, self._ask(t, now))]

    # --- current item ---------------------------------------------------------------------------

    def set_current(self, seq: int) -> Answer:
        """Make ``seq`` the current item (the runner flies it next, or at once in Mission mode)."""
        n = len(self.plan.items)
        if not 0 <= seq < n:
            return mavlink.MAV_RESULT_DENIED, f"Mission: no item {seq} (mission has {n})"
        self.plan.current = seq
        self.plan.complete = False
        return mavlink.MAV_RESULT_ACCEPTED, None

    def set_current_command(self, p: tuple[float, ...]) -> Answer:
        """MAV_CMD_DO_SET_MISSION_CURRENT: param1 seq (-1: unchanged); param2 (reset) ignored, as
        there are no jump counters."""
        if not math.isfinite(p[0]) or p[0] != int(p[0]):
            return mavlink.MAV_RESULT_DENIED, "Mission: item number must be an integer"
        if p[0] == -1:
            return mavlink.MAV_RESULT_ACCEPTED, None
        return self.set_current(int(p[0]))

    def mission_current(self) -> mavlink.MAVLink_mission_current_message:
        plan = self.plan
        mode = IN_MISSION_MODE if plan.mode_active else SUSPENDED
        return mavlink.MAVLink_mission_current_message(
            plan.current, len(plan.items), plan.state, mode
        )

    # --- upload ---------------------------------------------------------------------------------

    def _count(self, partner, channel, count: int, mtype: int, now: float) -> list[Outgoing]:
        if mtype != MISSION:
            return [(channel, self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mtype))]
        refused = self._busy(partner) or self._flying("upload")
        if refused:
            return self._refuse(partner, channel, mavlink.MAV_MISSION_DENIED, refused)
        if count > MAX_ITEMS:
            text = f"Mission refused: {count} items (at most {MAX_ITEMS})"
            return self._refuse(partner, channel, mavlink.MAV_MISSION_NO_SPACE, text)
        if count == 0:
            self.transfer = None
            self.plan.replace(())
            return [(channel, self._ack(partner, mavlink.MAV_MISSION_ACCEPTED))]
        t = _Transfer(True, partner, channel, count, progress_at=now, heard_at=now)
        self.transfer = t
        return [(channel, self._ask(t, now))]

    def _item(self, partner, channel, m, now: float) -> list[Outgoing]:
        t = self.transfer
        if t is None or not t.upload or t.partner != partner:
            if self._last_upload == (partner, m.seq + 1):  # our ACK was lost: say it again
                return [(channel, self._ack(partner, mavlink.MAV_MISSION_ACCEPTED))]
            return []  # no upload from this tool: nothing to answer (PX4 ignores it too)
        expected = len(t.received)
        if m.seq >= t.count:
            self.transfer = None
            text = f"Mission refused: item {m.seq} of {t.count}"
            return self._refuse(partner, channel, mavlink.MAV_MISSION_INVALID_SEQUENCE, text)
        if m.seq != expected:  # a duplicate or one ahead: dropped, the expected one asked again
            return [(channel, self._ask(t, now))]
        item = MissionItem.from_message(m)
        problem = check_item(item, self.generation_available)
        if problem is not None:
            self.transfer = None
            code, reason = problem
            return self._refuse(partner, channel, code, f"Mission item {m.seq}: {reason}")
        t.received.append(item)
        if len(t.received) < t.count:
            t.progress_at = now
            return [(channel, self._ask(t, now))]
        self.transfer = None
        self.plan.replace(tuple(t.received))
        self._last_upload = (partner, t.count)
        return [
            (channel, self._ack(partner, mavlink.MAV_MISSION_ACCEPTED)),
            (None, self.mission_current()),
        ]

    def _ask(self, t: _Transfer, now: float) -> mavlink.MAVLink_message:
        t.sent_at = now
        return mavlink.MAVLink_mission_request_int_message(*t.partner, len(t.received), MISSION)

    # --- download -------------------------------------------------------------------------------

    def _request_list(self, partner, channel, mtype: int, now: float) -> list[Outgoing]:
        if mtype in _OTHER_TYPES:
            return [(channel, mavlink.MAVLink_mission_count_message(*partner, 0, mtype))]
        if mtype != MISSION:
            return [(channel, self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mtype))]
        refused = self._busy(partner)
        if refused:
            return self._refuse(partner, channel, mavlink.MAV_MISSION_DENIED, refused)
        n = len(self.plan.items)
        self.transfer = _Transfer(False, partner, channel, n, heard_at=now) if n else None
        return [(channel, mavlink.MAVLink_mission_count_message(*partner, n, MISSION))]

    def _request(self, partner, channel, seq: int, mtype: int) -> list[Outgoing]:
        items = self.plan.items if mtype == MISSION else ()
        if not 0 <= seq < len(items):
            t = self.transfer
            if t is not None and not t.upload and t.partner == partner:
                self.transfer = None
            code = mavlink.MAV_MISSION_INVALID_SEQUENCE
            return [(channel, self._ack(partner, code, mtype))]
        # served whether or not a download is going on: reading the mission is harmless
        current = seq == self.plan.current
        return [(channel, items[seq].message(seq, current, partner))]

    # --- clear ----------------------------------------------------------------------------------

    def _clear(self, partner, channel, mtype: int) -> list[Outgoing]:
        if mtype in _OTHER_TYPES:
            return [(channel, self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mtype))]
        if mtype not in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            return [(channel, self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mtype))]
        refused = self._flying("clear")
        if refused:
            return self._refuse(partner, channel, mavlink.MAV_MISSION_DENIED, refused, mtype)
        self.plan.replace(())
        return [
            (channel, self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mtype)),
            (None, self.mission_current()),
        ]

    # --- helpers --------------------------------------------------------------------------------

    def _for_us(self, m) -> bool:
        return getattr(m, "target_system", self.system_id) in (0, self.system_id) and getattr(
            m, "target_component", self.component_id
        ) in (0, self.component_id)

    def _busy(self, partner) -> str | None:
        t = self.transfer
        if t is not None and t.partner != partner:
            return "Mission transfer refused: another tool's is going on"
        return None

    def _flying(self, what: str) -> str | None:
        if self.plan.mode_active:
            return f"Mission {what} refused: the mission is flying (Hold first)"
        return None

    def _ack(self, partner, result: int, mtype: int = MISSION) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_mission_ack_message(*partner, result, mtype)

    def _refuse(self, partner, channel, result: int, text: str, mtype: int = MISSION):
        return [(channel, self._ack(partner, result, mtype)), *self._say(channel, text)]

    def _say(self, channel, text: str) -> list[Outgoing]:
        """A warning for ``channel`` (None: every tool), in chunks if it is long."""
        return [(channel, m) for m in self.texts.messages(text, mavlink.MAV_SEVERITY_WARNING)]
