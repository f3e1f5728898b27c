"""Missions on both personalities: the protocol's firmware details and AUTO execution, in sim time."""

from __future__ import annotations

import math

from agent.sim.tests.conftest import M

REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
GUIDED, AUTO = 4, 3
PX4_MISSION = (1, 4, 4)  # DO_SET_MODE params: custom, main AUTO, sub MISSION


def item(s, seq: int, spec: tuple) -> None:
    """Send item ``seq``: (command, north m, east m, relative alt m[, param1])."""
    command, north, east, alt, *rest = spec
    p1 = rest[0] if rest else 0.0
    lat, lon = s.v.frame.to_global(north, east)
    lat_e7, lon_e7 = round(lat * 1e7), round(lon * 1e7)
    s.send(
        lambda mav: mav.mission_item_int_send(
            1, 1, seq, REL, command, 0, 1, p1, 0, 0, math.nan, lat_e7, lon_e7, alt, 0
        )
    )


REQUESTS = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK")


def upload(s, items: list[tuple]) -> int:
    """Answers the vehicle's requests with ``items``; returns the MISSION_ACK's type."""
    seen, answered = len(s.received), set()
    s.send(lambda mav: mav.mission_count_send(1, 1, len(items), 0))
    while True:
        first = seen
        assert s.run(2, lambda first=first: any(m.get_type() in REQUESTS for m in s.received[first:]))
        for msg in s.received[first:]:
            seen += 1
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            if msg.get_type() in REQUESTS and msg.seq not in answered:
                answered.add(msg.seq)
                item(s, msg.seq, items[msg.seq])


def reached(s) -> list[int]:
    """Items reported reached, each once (PX4 repeats the last one with MISSION_CURRENT)."""
    return list(dict.fromkeys(m.seq for m in s.of_type("MISSION_ITEM_REACHED")))


def test_px4_retries_a_lost_item_request_every_250_ms_and_gives_up_after_5_s(stepped):
    s = stepped("px4")
    s.send(lambda mav: mav.mission_count_send(1, 1, 2, 0))
    s.run(1.0)
    requests = s.of_type("MISSION_REQUEST_INT")
    assert 3 <= len(requests) <= 5 and {r.seq for r in requests} == {0}
    s.run(5.0)
    assert "Operation timeout" in s.texts()


def test_px4_refuses_an_unsupported_command_and_frame(stepped):
    s = stepped("px4")
    s.send(lambda mav: mav.mission_count_send(1, 1, 1, 0))
    s.run(0.1)
    s.send(
        lambda mav: mav.mission_item_int_send(
            1, 1, 0, REL, M.MAV_CMD_NAV_LOITER_TURNS, 0, 1, 1, 0, 0, 0, 0, 0, 5, 0
        )
    )
    assert s.of_type("MISSION_ACK")[-1].type == M.MAV_MISSION_UNSUPPORTED
    s.send(lambda mav: mav.mission_count_send(1, 1, 1, 0))
    s.run(0.1)
    s.send(
        lambda mav: mav.mission_item_int_send(
            1, 1, 0, M.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5, 0
        )
    )
    assert s.of_type("MISSION_ACK")[-1].type == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_ardupilot_requests_with_the_legacy_message_cancels_after_8_s_and_keeps_home_at_item_0(stepped):
    s = stepped("ardupilot")
    s.run(3.5)
    s.send(lambda mav: mav.mission_count_send(1, 1, 3, 0))
    s.run(2.5)
    assert not s.of_type("MISSION_REQUEST_INT")
    assert [r.seq for r in s.of_type("MISSION_REQUEST")] == [0, 0, 0]  # again every second
    s.run(7.0)
    assert s.of_type("MISSION_ACK")[-1].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert "Mission upload timeout" in s.texts()
    start = len(s.received)
    s.send(lambda mav: mav.mission_request_list_send(1, 1, 0))
    assert s.of_type("MISSION_COUNT", start)[-1].count == 1  # home only
    s.send(lambda mav: mav.mission_request_send(1, 1, 0, 0))  # the legacy request: a float item
    home = s.of_type("MISSION_ITEM", start)[-1]
    assert home.frame == M.MAV_FRAME_GLOBAL and abs(home.x - 40.633490) < 1e-5
    assert "got MISSION_REQUEST; use MISSION_REQUEST_INT!" in s.texts(start)


def test_px4_flies_a_mission_from_the_ground_and_lands_at_its_end(stepped):
    s = stepped("px4")
    s.run(3.5)
    mission = [
        (M.MAV_CMD_NAV_WAYPOINT, 0, 0, 8),
        (M.MAV_CMD_NAV_LOITER_TIME, 20, 0, 8, 3.0),
        (M.MAV_CMD_NAV_WAYPOINT, 20, 20, 8),
        (M.MAV_CMD_NAV_LAND, 20, 20, 0),
    ]
    assert upload(s, mission) == M.MAV_MISSION_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_DO_SET_MODE, *PX4_MISSION) == M.MAV_RESULT_ACCEPTED
    assert s.run(10, lambda: s.v.relative_alt > 7.5)  # climbs first: no takeoff item
    assert math.hypot(s.v.kin.n, s.v.kin.e) < 0.5
    assert s.run(20, lambda: math.hypot(s.v.kin.n - 20, s.v.kin.e) < 2.0)  # NAV_ACC_RAD
    at_loiter = s.now
    assert s.run(10, lambda: 1 in reached(s))
    assert 2.9 <= s.now - at_loiter <= 3.5  # LOITER_TIME's 3 s there before it counts as reached
    assert s.run(60, lambda: not s.v.armed)
    assert reached(s)[:4] == [0, 1, 2, 3]
    assert math.hypot(s.v.kin.n - 20, s.v.kin.e - 20) < 1.0
    assert "Mission finished, landed" in s.texts()


def test_px4_holds_in_mission_mode_after_a_last_waypoint_and_mission_start_arms(stepped):
    s = stepped("px4")
    s.run(3.5)
    assert s.long(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_DENIED  # no mission
    assert upload(s, [(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 5), (M.MAV_CMD_NAV_WAYPOINT, 15, 0, 5)]) == 0
    assert s.long(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    assert s.v.armed
    assert s.run(40, lambda: "Mission finished, loitering" in s.texts())
    s.run(3.0)
    assert s.p.mode_name() == "AUTO.MISSION" and s.v.kin.ground_speed() < 0.1
    assert math.hypot(s.v.kin.n - 15, s.v.kin.e) < 2.0
    currents = s.of_type("MISSION_CURRENT")
    assert currents[-1].seq == 1 and currents[-1].total == 2


def test_ardupilot_runs_auto_only_once_auto_armed_and_ends_with_rtl(stepped):
    s = stepped("ardupilot", params={"RTL_ALT": 1000})
    s.run(3.5)
    home = (M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0)
    mission = [home, (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 6), (M.MAV_CMD_NAV_WAYPOINT, 20, 0, 6),
               (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0)]  # fmt: skip
    assert upload(s, mission) == M.MAV_MISSION_ACCEPTED
    assert "Flight plan received" in s.texts()
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, AUTO) == M.MAV_RESULT_ACCEPTED
    s.run(3.0)
    assert s.v.landed  # armed in AUTO but not "auto armed": the motors stay idle
    assert s.long(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    assert s.run(15, lambda: s.v.relative_alt > 5.5)
    assert "Mission: 1 Takeoff" in s.texts()
    assert s.run(30, lambda: 2 in reached(s))
    assert s.run(90, lambda: not s.v.armed)
    assert reached(s) == [1, 2, 3] and math.hypot(s.v.kin.n, s.v.kin.e) < 0.5
    assert s.p.mode_name() == "AUTO"  # the return ran inside AUTO


def test_ardupilot_refuses_auto_on_the_ground_without_a_takeoff_item(stepped):
    s = stepped("ardupilot")
    s.run(3.5)
    assert upload(s, [(M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0), (M.MAV_CMD_NAV_WAYPOINT, 20, 0, 6)]) == 0
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, AUTO) == M.MAV_RESULT_FAILED
    assert "Auto: Missing Takeoff Cmd" in s.texts()
    assert "Mode change to AUTO failed: init failed" in s.texts()


def test_ardupilot_guided_goto_by_a_mission_item_with_current_2(stepped):
    s = stepped("ardupilot")
    s.run(3.5)
    lat, lon = s.v.frame.to_global(30.0, 0.0)

    def goto(mav):  # dronekit's simple_goto: a float MISSION_ITEM, current 2
        mav.mission_item_send(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 2, 0, 0, 0, 0, 0, lat, lon, 7, 0)

    s.send(goto)
    assert s.of_type("MISSION_ACK")[-1].type == M.MAV_MISSION_ERROR  # not in GUIDED
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) == M.MAV_RESULT_ACCEPTED
    assert s.run(15, lambda: s.v.relative_alt > 4.9)
    s.send(goto)
    assert s.of_type("MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED
    assert s.run(30, lambda: math.hypot(s.v.kin.n - 30, s.v.kin.e) < 0.5 and abs(s.v.relative_alt - 7) < 0.3)


def test_mission_set_current_is_confirmed_by_mission_current_or_refused_in_a_statustext(stepped):
    s = stepped("px4")
    assert upload(s, [(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 5), (M.MAV_CMD_NAV_WAYPOINT, 15, 0, 5)]) == 0
    start = len(s.received)
    s.send(lambda mav: mav.mission_set_current_send(1, 1, 1))
    assert s.of_type("MISSION_CURRENT", start)[-1].seq == 1
    s.send(lambda mav: mav.mission_set_current_send(1, 1, 5))
    assert "WPM: WP CURR CMD: Not in list" in s.texts(start)
    s.send(lambda mav: mav.mission_clear_all_send(1, 1, 0))
    assert s.of_type("MISSION_ACK", start)[-1].type == M.MAV_MISSION_ACCEPTED
    assert s.p.mission.protocol.count(0) == 0
