"""The vehicle's mission protocol on its own (no sockets): upload, download, clear, set current,
fence and rally, timeouts, and each refusal with the MISSION_ACK error that names the problem. The
tool's messages are pymavlink messages as a ground station would send them."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from firmware_py.generation import AWE_START_GENERATION
from firmware_py.mission_protocol import (
    ITEM_TIMEOUT,
    MAX_ITEMS,
    UPLOAD_TIMEOUT,
    MissionPlan,
    MissionProtocol,
)
from links.hil import HOME_ALT_M, f32, lat_lon_of

GCS = (255, 190)
CHANNEL = "gcs"
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
NAN = math.nan


def tool_message(m: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """``m`` as the vehicle receives it: packed by a ground station and parsed again."""
    sender = mavlink.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    parser = mavlink.MAVLink(None)
    return parser.parse_buffer(m.pack(sender))[0]


def item(seq: int, command: int, frame: int = REL, p=(0.0, 0.0, 0.0, NAN), x=0, y=0, z=0.0,
         legacy: bool = False) -> mavlink.MAVLink_message:  # fmt: skip
    cls = (
        mavlink.MAVLink_mission_item_message if legacy else mavlink.MAVLink_mission_item_int_message
    )
    return cls(1, 1, seq, frame, command, 0, 1, *p, x, y, z, MISSION)


def takeoff(seq: int = 0, z: float = 10.0) -> mavlink.MAVLink_message:
    return item(seq, mavlink.MAV_CMD_NAV_TAKEOFF, z=z)


def waypoint(seq: int, east: float = 5.0, z: float = 10.0, hold: float = 1.0):
    lat, lon = lat_lon_of(0.0, -east)  # east = -y_F
    return item(seq, mavlink.MAV_CMD_NAV_WAYPOINT, p=(hold, 0.0, 0.0, NAN), x=lat, y=lon, z=z)


def land(seq: int):
    return item(seq, mavlink.MAV_CMD_NAV_LAND)


def generation(seq: int, cycles: float = 2.0, strategy: float = 1.0):
    return item(seq, AWE_START_GENERATION, mavlink.MAV_FRAME_MISSION, (cycles, strategy, 0, 0))


class Session:
    """A protocol server and the clock, fed as the link feeds it."""

    def __init__(self, generation_available: bool = True) -> None:
        self.plan = MissionPlan()
        self.server = MissionProtocol(self.plan, 1, 1, generation_available)
        self.now = 100.0

    def send(self, m: mavlink.MAVLink_message) -> list[mavlink.MAVLink_message]:
        """The replies to the tool (and broadcasts) for one message."""
        out = self.server.handle(tool_message(m), CHANNEL, self.now)
        assert all(channel in (CHANNEL, None) for channel, _ in out)
        return [reply for _, reply in out]

    def upload(self, items: list, mission_type: int = MISSION) -> mavlink.MAVLink_message:
        """Upload as a ground station does; the vehicle's final MISSION_ACK."""
        replies = self.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), mission_type))
        while True:
            asked = [r for r in replies if r.get_type() == "MISSION_REQUEST_INT"]
            acks = [r for r in replies if r.get_type() == "MISSION_ACK"]
            if acks:
                return acks[0]
            assert len(asked) == 1, replies
            assert asked[0].target_system == GCS[0] and asked[0].target_component == GCS[1]
            replies = self.send(items[asked[0].seq])

    def download(self) -> list[mavlink.MAVLink_message]:
        (count,) = self.send(mavlink.MAVLink_mission_request_list_message(1, 1, MISSION))
        got = []
        for seq in range(count.count):
            (m,) = self.send(mavlink.MAVLink_mission_request_int_message(1, 1, seq, MISSION))
            got.append(m)
        self.send(mavlink.MAVLink_mission_ack_message(1, 1, 0, MISSION))
        return got


def fields(m) -> tuple:
    return (m.seq, m.frame, m.command, m.autocontinue, m.param1, m.param2, m.param3,
            _nan_safe(m.param4), m.x, m.y, m.z)  # fmt: skip


def _nan_safe(v: float):
    return "nan" if math.isnan(v) else v


def test_an_uploaded_mission_downloads_identical():
    s = Session()
    sent = [takeoff(), waypoint(1), generation(2), land(3)]
    ack = s.upload(sent)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.target_system == GCS[0]
    assert s.plan.current == 0 and len(s.plan.items) == 4
    got = s.download()
    assert [fields(m) for m in got] == [fields(tool_message(m)) for m in sent]
    assert [m.current for m in got] == [1, 0, 0, 0]
    assert s.server.transfer is None  # the tool's ACK ended the download


def test_legacy_mission_item_answers_are_stored_in_the_int_frame():
    s = Session()
    lat, lon = lat_lon_of(0.0, -5.0)
    legacy = item(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                  p=(0, 0, 0, NAN), x=lat * 1e-7, y=lon * 1e-7, z=10.0, legacy=True)  # fmt: skip
    assert s.upload([legacy]).type == mavlink.MAV_MISSION_ACCEPTED
    # a legacy MISSION_REQUEST is answered with MISSION_ITEM_INT, as the protocol says
    (m,) = s.send(mavlink.MAVLink_mission_request_message(1, 1, 0, MISSION))
    assert m.get_type() == "MISSION_ITEM_INT" and m.frame == REL
    # MISSION_ITEM carried float32 degrees; stored rounded to 1e-7 deg
    assert (m.x, m.y) == (round(f32(lat * 1e-7) * 1e7), round(f32(lon * 1e-7) * 1e7))


def test_an_empty_upload_and_clear_all_remove_the_mission():
    s = Session()
    s.upload([takeoff(), land(1)])
    assert s.upload([]).type == mavlink.MAV_MISSION_ACCEPTED and s.plan.items == ()
    s.upload([takeoff(), land(1)])
    replies = s.send(mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION))
    assert replies[0].type == mavlink.MAV_MISSION_ACCEPTED and s.plan.items == ()
    assert replies[1].get_type() == "MISSION_CURRENT" and replies[1].total == 0
    assert replies[1].mission_state == mavlink.MISSION_STATE_NO_MISSION


def test_fence_and_rally_download_empty_clear_and_refuse_uploads():
    s = Session()
    for mtype in (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY):
        (count,) = s.send(mavlink.MAVLink_mission_request_list_message(1, 1, mtype))
        assert count.count == 0 and count.mission_type == mtype
        (ack,) = s.send(mavlink.MAVLink_mission_clear_all_message(1, 1, mtype))
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == mtype
        ack = s.upload([takeoff()], mission_type=mtype)
        assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED and ack.mission_type == mtype
    assert s.server.transfer is None


BAD_ITEMS = [
    (item(0, mavlink.MAV_CMD_NAV_LOITER_UNLIM), mavlink.MAV_MISSION_UNSUPPORTED),
    (
        item(0, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_FRAME_LOCAL_NED, z=10.0),
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    ),
    (item(0, AWE_START_GENERATION, REL, (2, 0, 0, 0)), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    (takeoff(z=1.0), mavlink.MAV_MISSION_INVALID_PARAM7),  # below 2 m
    (takeoff(z=NAN), mavlink.MAV_MISSION_INVALID_PARAM7),
    (waypoint(0, z=500.0), mavlink.MAV_MISSION_INVALID_PARAM7),  # above 120 m
    (waypoint(0, hold=NAN), mavlink.MAV_MISSION_INVALID_PARAM1),
    (waypoint(0, hold=-1.0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (
        item(
            0,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            p=(0, -1.0, 0, NAN),
            x=lat_lon_of(0, 0)[0],
            y=lat_lon_of(0, 0)[1],
            z=10.0,
        ),
        mavlink.MAV_MISSION_INVALID_PARAM2,
    ),
    (waypoint(0, east=300.0), mavlink.MAV_MISSION_INVALID_PARAM6_Y),  # 300 m east of home
    (
        item(
            0,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            x=lat_lon_of(300.0, 0.0)[0],
            y=lat_lon_of(0, 0)[1],
            z=10.0,
        ),
        mavlink.MAV_MISSION_INVALID_PARAM5_X,
    ),
    (generation(0, cycles=0), mavlink.MAV_MISSION_INVALID_PARAM1),
    (generation(0, cycles=1.5), mavlink.MAV_MISSION_INVALID_PARAM1),
    (generation(0, cycles=NAN), mavlink.MAV_MISSION_INVALID_PARAM1),
    (generation(0, strategy=7), mavlink.MAV_MISSION_INVALID_PARAM2),
]


@pytest.mark.parametrize(("bad", "result"), BAD_ITEMS)
def test_an_invalid_item_ends_the_upload_with_its_error_and_keeps_the_old_mission(bad, result):
    s = Session()
    s.upload([takeoff(), land(1)])
    old = s.plan.items
    s.send(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION))
    replies = s.send(bad)
    assert replies[0].get_type() == "MISSION_ACK" and replies[0].type == result
    assert replies[1].get_type() == "STATUSTEXT" and "item 0" in replies[1].text
    assert s.plan.items == old and s.server.transfer is None


def test_amsl_altitudes_are_above_mean_sea_level():
    s = Session()
    amsl = mavlink.MAV_FRAME_GLOBAL_INT
    ok = item(0, mavlink.MAV_CMD_NAV_TAKEOFF, amsl, z=HOME_ALT_M + 10.0)
    assert s.upload([ok]).type == mavlink.MAV_MISSION_ACCEPTED
    assert s.plan.items[0].height() == pytest.approx(10.0)
    low = item(0, mavlink.MAV_CMD_NAV_TAKEOFF, amsl, z=10.0)  # 10 m AMSL: far below home
    assert s.upload([low]).type == mavlink.MAV_MISSION_INVALID_PARAM7


def test_the_generation_item_is_refused_without_a_generation_control():
    s = Session(generation_available=False)
    ack = s.upload([takeoff(), generation(1), land(2)])
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED


def test_too_many_items_is_no_space():
    s = Session()
    replies = s.send(mavlink.MAVLink_mission_count_message(1, 1, MAX_ITEMS + 1, MISSION))
    assert replies[0].type == mavlink.MAV_MISSION_NO_SPACE and s.server.transfer is None


def test_items_out_of_order_are_asked_again_and_one_past_the_count_is_invalid_sequence():
    s = Session()
    s.send(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION))
    (ask,) = s.send(land(1))  # ahead of seq 0: dropped, 0 asked again
    assert ask.get_type() == "MISSION_REQUEST_INT" and ask.seq == 0
    s.send(takeoff())
    (ask,) = s.send(takeoff())  # a duplicate of 0: 1 asked again
    assert ask.seq == 1
    replies = s.send(land(2))  # the tool announced 2 items
    assert replies[0].type == mavlink.MAV_MISSION_INVALID_SEQUENCE and s.plan.items == ()


def test_a_download_request_past_the_end_is_invalid_sequence():
    s = Session()
    s.upload([takeoff()])
    (ack,) = s.send(mavlink.MAVLink_mission_request_int_message(1, 1, 1, MISSION))
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE


def test_an_unanswered_item_request_is_sent_again_then_the_upload_is_cancelled():
    s = Session()
    s.upload([takeoff()])
    s.send(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION))
    assert s.server.update(s.now + 0.5 * ITEM_TIMEOUT) == []  # not yet
    start, asked = s.now, 0
    while s.now + 1.1 * ITEM_TIMEOUT - start <= UPLOAD_TIMEOUT:
        s.now += 1.1 * ITEM_TIMEOUT
        ((channel, ask),) = s.server.update(s.now)
        assert channel == CHANNEL and ask.get_type() == "MISSION_REQUEST_INT" and ask.seq == 0
        asked += 1
    assert asked == int(UPLOAD_TIMEOUT / (1.1 * ITEM_TIMEOUT))  # PX4: every 0.25 s for 5 s
    s.now += 1.1 * ITEM_TIMEOUT
    (_, ack), (_, text) = s.server.update(s.now)
    assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED and "timed out" in text.text
    assert s.server.transfer is None and len(s.plan.items) == 1  # the old mission stays


def test_a_tool_two_seconds_late_per_item_still_uploads():
    """MAVProxy on a loaded machine answered each item request about 2 s late (tried); with
    PX4's protocol timeout the vehicle keeps asking and takes the mission."""
    s = Session()
    items = [takeoff(), generation(1), land(2)]
    s.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), MISSION))
    for item in items:
        for _ in range(8):  # 2 s of silence, asked again every ITEM_TIMEOUT
            s.now += 1.01 * ITEM_TIMEOUT
            ((_, ask),) = s.server.update(s.now)
            assert ask.get_type() == "MISSION_REQUEST_INT" and ask.seq == item.seq
        replies = s.send(item)
    assert (
        replies[0].get_type() == "MISSION_ACK" and replies[0].type == mavlink.MAV_MISSION_ACCEPTED
    )
    assert len(s.plan.items) == len(items)


def test_a_resent_last_item_gets_the_ack_again():
    s = Session()
    items = [takeoff(), land(1)]
    assert s.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
    (ack,) = s.send(items[1])  # the tool missed the ACK and sends its last item again
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED


def test_a_second_tool_cannot_start_a_transfer_during_another_ones():
    s = Session()
    s.send(mavlink.MAVLink_mission_count_message(1, 1, 2, MISSION))
    other = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
    m = mavlink.MAVLink(None).parse_buffer(
        mavlink.MAVLink_mission_request_list_message(1, 1, MISSION).pack(other)
    )[0]
    out = s.server.handle(m, "api", s.now)
    assert out[0][1].type == mavlink.MAV_MISSION_DENIED and out[0][0] == "api"


def test_upload_and_clear_are_denied_while_the_mission_flies():
    s = Session()
    s.upload([takeoff(), land(1)])
    s.plan.mode_active = True
    assert s.upload([takeoff()]).type == mavlink.MAV_MISSION_DENIED
    (ack, *said) = s.send(mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION))
    text = "".join(m.text for m in said)  # 57 characters: two chunks
    assert ack.type == mavlink.MAV_MISSION_DENIED and text.endswith("(Hold first)")
    assert len(s.plan.items) == 2


def test_set_current_by_message_and_by_command():
    s = Session()
    s.upload([takeoff(), waypoint(1), land(2)])
    (cur,) = s.send(mavlink.MAVLink_mission_set_current_message(1, 1, 2))
    assert cur.get_type() == "MISSION_CURRENT" and cur.seq == 2 and cur.total == 3
    (text,) = s.send(mavlink.MAVLink_mission_set_current_message(1, 1, 3))
    assert text.get_type() == "STATUSTEXT" and s.plan.current == 2
    assert s.server.set_current_command((1.0, NAN)) == (mavlink.MAV_RESULT_ACCEPTED, None)
    assert s.plan.current == 1
    assert s.server.set_current_command((-1.0, NAN))[0] == mavlink.MAV_RESULT_ACCEPTED
    assert s.plan.current == 1  # -1: unchanged
    assert s.server.set_current_command((5.0, NAN))[0] == mavlink.MAV_RESULT_DENIED


def test_messages_for_another_vehicle_are_ignored():
    s = Session()
    assert s.send(mavlink.MAVLink_mission_count_message(2, 1, 1, MISSION)) == []
    assert s.send(mavlink.MAVLink_mission_request_list_message(1, 42, MISSION)) == []
