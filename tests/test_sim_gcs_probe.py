"""A ground station's housekeeping against both simulator personalities, over real sockets.

A plain pymavlink client, as QGroundControl, MAVProxy or dronekit do it on connect: the parameter
list with each parameter's type, the mission protocol (list, upload, download, clear), time sync,
home, and requested messages. Each answer is checked against what the real firmware answers.
"""

from __future__ import annotations

import os
import struct
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

import pytest
from pymavlink import mavutil

from tests.support.fleet import Simulator

mavutil.set_dialect("ardupilotmega")
M = mavutil.mavlink
HOME = (40.633490, -8.660815)


class Gcs:
    """A pymavlink GCS on one vehicle's link, with helpers that wait by deadline."""

    def __init__(self, url: str):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.texts: list[str] = []

    def recv(self, types: set[str], timeout: float = 5.0, cond=None):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            if msg.get_type() in types and (cond is None or cond(msg)):
                return msg
        return None

    def long(self, command: int, *p: float):
        self.conn.mav.command_long_send(1, 1, command, 0, *p, *[0.0] * (7 - len(p)))
        ack = self.recv({"COMMAND_ACK"}, cond=lambda m: m.command == command)
        return None if ack is None else ack.result

    def params(self) -> dict[str, tuple[float, int]]:
        self.conn.mav.param_request_list_send(1, 1)
        got: dict[str, tuple[float, int]] = {}
        count = None
        while count is None or len(got) < count:
            msg = self.recv({"PARAM_VALUE"}, timeout=5)
            assert msg is not None, f"parameter list stopped at {len(got)} of {count}"
            count = msg.param_count
            got[msg.param_id] = (msg.param_value, msg.param_type)
        return got

    def upload(self, items: list[tuple[int, int, float, float, float]]) -> int:
        """(frame, command, lat, lon, alt) items; returns the MISSION_ACK type."""
        self.conn.mav.mission_count_send(1, 1, len(items), M.MAV_MISSION_TYPE_MISSION)
        while True:
            msg = self.recv({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"})
            assert msg is not None, "the vehicle stopped asking for items"
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            frame, command, lat, lon, alt = items[msg.seq]
            self.conn.mav.mission_item_int_send(
                1, 1, msg.seq, frame, command, 0, 1, 0, 0, 0, float("nan"),
                round(lat * 1e7), round(lon * 1e7), alt, M.MAV_MISSION_TYPE_MISSION,
            )  # fmt: skip

    def download(self) -> list:
        self.conn.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
        count = self.recv({"MISSION_COUNT"})
        assert count is not None
        items = []
        for seq in range(count.count):
            self.conn.mav.mission_request_int_send(1, 1, seq, M.MAV_MISSION_TYPE_MISSION)
            item = self.recv({"MISSION_ITEM_INT"}, cond=lambda m, s=seq: m.seq == s)
            assert item is not None, f"item {seq} never came"
            items.append(item)
        self.conn.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION)
        return items

    def ask(self, command: int, msg_id: int, *p: float) -> tuple[int | None, Any]:
        """A command answered by a message: the ACK's result and the message, whichever comes
        first (the firmwares differ)."""
        self.conn.mav.command_long_send(1, 1, command, 0, *p, *[0.0] * (7 - len(p)))
        result, found, deadline = None, None, time.monotonic() + 5
        while time.monotonic() < deadline and (result is None or (result == 0 and found is None)):
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                result = msg.result
            elif msg.get_msgId() == msg_id:
                found = msg
        return result, found

    def request(self, msg_id: int) -> tuple[int | None, object]:
        return self.ask(M.MAV_CMD_REQUEST_MESSAGE, msg_id, msg_id)

    def close(self) -> None:
        self.conn.close()


#: Per firmware: the parameters' declared types, how items are requested, the offset of the first
#: plan item (ArduPilot keeps home at 0), the answer to REQUEST_MESSAGE(PROTOCOL_VERSION) and
#: REQUEST_MESSAGE(MISSION_CURRENT).
FIRMWARE = {
    "px4": {
        "types": {"MAV_SYS_ID": M.MAV_PARAM_TYPE_INT32, "MIS_TAKEOFF_ALT": M.MAV_PARAM_TYPE_REAL32},
        "first": 0,
        "protocol_version": M.MAV_RESULT_ACCEPTED,
        "mission_current": M.MAV_RESULT_DENIED,
    },
    "ardupilot": {
        "types": {
            "SYSID_THISMAV": M.MAV_PARAM_TYPE_INT16,
            "ARMING_CHECK": M.MAV_PARAM_TYPE_INT32,
            "DISARM_DELAY": M.MAV_PARAM_TYPE_INT8,
            "WPNAV_SPEED": M.MAV_PARAM_TYPE_REAL32,
        },
        "first": 1,
        "protocol_version": M.MAV_RESULT_FAILED,
        "mission_current": M.MAV_RESULT_ACCEPTED,
    },
}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_ground_station_gets_the_firmware_answers_on_connect(autopilot: str):
    sim = Simulator([autopilot], speedup=2.0, ready_after_s=1.0)
    gcs = Gcs(
        ("udpin:127.0.0.1:{}" if autopilot == "px4" else "tcp:127.0.0.1:{}").format(
            sim.ports[0][0] if autopilot == "px4" else sim.ports[0][1]
        )
    )
    fw = FIRMWARE[autopilot]
    try:
        assert gcs.recv({"HEARTBEAT"}) is not None
        params = gcs.params()
        for name, ptype in fw["types"].items():
            _value, got_type = params[name]
            assert got_type == ptype, name
        if autopilot == "px4":  # INT32 travels bytewise: MAV_SYS_ID 1 is the float with bits 1
            assert struct.pack("<f", params["MAV_SYS_ID"][0]) == struct.pack("<i", 1)
        else:  # converted: the value itself
            assert params["SYSID_THISMAV"][0] == 1.0

        # TIMESYNC: a request (tc1 0) comes back with ts1 and the vehicle's clock.
        gcs.conn.mav.timesync_send(0, 123456789)
        sync = gcs.recv({"TIMESYNC"}, cond=lambda m: m.ts1 == 123456789)
        assert sync is not None and sync.tc1 > 0

        # Home, once the estimator has a position.
        assert gcs.recv({"HEARTBEAT"}) is not None
        time.sleep(1.0)
        result, home = gcs.ask(M.MAV_CMD_GET_HOME_POSITION, M.MAVLINK_MSG_ID_HOME_POSITION)
        assert result == M.MAV_RESULT_ACCEPTED
        assert home is not None and abs(home.latitude / 1e7 - HOME[0]) < 1e-5

        result, _ = gcs.request(M.MAVLINK_MSG_ID_SYSTEM_TIME)
        assert result == M.MAV_RESULT_ACCEPTED
        assert gcs.request(300)[0] == fw["protocol_version"]  # PROTOCOL_VERSION
        assert gcs.request(M.MAVLINK_MSG_ID_MISSION_CURRENT)[0] == fw["mission_current"]

        # The mission protocol: an empty list, an upload, the same items back, a clear.
        first = fw["first"]
        assert len(gcs.download()) == first
        rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        plan = [(rel, M.MAV_CMD_NAV_WAYPOINT, HOME[0], HOME[1], 0.0)] * first + [
            (rel, M.MAV_CMD_NAV_TAKEOFF, HOME[0], HOME[1], 10.0),
            (rel, M.MAV_CMD_NAV_WAYPOINT, HOME[0] + 0.0002, HOME[1], 10.0),
            (rel, M.MAV_CMD_NAV_LAND, HOME[0] + 0.0002, HOME[1], 0.0),
        ]
        assert gcs.upload(plan) == M.MAV_MISSION_ACCEPTED
        items = gcs.download()
        assert [i.command for i in items[first:]] == [c for _, c, *_ in plan[first:]]
        assert items[first + 1].x == round((HOME[0] + 0.0002) * 1e7)
        if first:  # ArduPilot: item 0 is home
            assert abs(items[0].x / 1e7 - HOME[0]) < 1e-5
        gcs.conn.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
        ack = gcs.recv({"MISSION_ACK"})
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        assert len(gcs.download()) == first
    finally:
        gcs.close()
        sim.stop()
