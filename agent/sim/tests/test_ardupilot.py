"""ArduPilot Copter personality over TCP: what ArduCopter SITL sends and answers (docs/simulator.md)."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from agent.sim.config import default_fleet
from agent.sim.tests.conftest import M, distance_m

HOME_ALT = 8.2
GUIDED, LOITER, RTL, LAND, STABILIZE = 4, 5, 6, 9, 0
POS_ONLY = 0x0DF8


def set_mode(c, mode: int) -> int | None:
    return c.long(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)


def guided_in_air(c, alt: float = 5.0) -> dict:
    c.heartbeat()
    c.wait_ready()
    assert set_mode(c, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == M.MAV_RESULT_ACCEPTED
    return c.until(lambda s: s["relative_alt"] > alt - 0.1, 5)


def target(c, lat: float, lon: float, rel_alt: float, mask: int = POS_ONLY) -> None:
    c.conn.mav.set_position_target_global_int_send(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, int(lat * 1e7), int(lon * 1e7), rel_alt,
        0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def test_it_identifies_as_ardupilot_and_boots_in_stabilize(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    hb = c.heartbeat()
    assert (hb.type, hb.autopilot, hb.custom_mode) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
    assert c.long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    ver = c.wait("AUTOPILOT_VERSION")
    assert ver.flight_sw_version == (4 << 24) | (7 << 16) | M.FIRMWARE_VERSION_TYPE_DEV
    assert bytes(ver.flight_custom_version) == b"90700977"


def test_it_is_silent_until_streams_are_requested(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    seen = set()
    deadline = time.monotonic() + 0.6
    while time.monotonic() < deadline:
        m = c.conn.recv_match(blocking=True, timeout=0.05)
        if m is not None:
            seen.add(m.get_type())
    assert seen <= {"HEARTBEAT", "PARAM_VALUE", "STATUSTEXT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN"}, seen
    assert "PARAM_VALUE" in seen  # the unsolicited burst after boot
    assert c.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 4) == M.MAV_RESULT_ACCEPTED
    assert c.wait("GLOBAL_POSITION_INT") is not None
    c.conn.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 4, 1)
    for mtype in ("ATTITUDE", "SYS_STATUS", "GPS_RAW_INT", "VFR_HUD", "BATTERY_STATUS", "EKF_STATUS_REPORT"):
        assert c.wait(mtype) is not None, mtype
    assert c.wait("EXTENDED_SYS_STATE", timeout=0.5) is None  # in no data-stream group
    assert c.set_interval(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2) == 0
    assert c.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND


def test_it_fails_arming_before_initialised_and_gives_the_reason_only_in_statustext(make_sim):
    _, c = make_sim("ardupilot", "tcp", speedup=1.0)
    c.heartbeat()
    c.set_interval(M.MAVLINK_MSG_ID_SYS_STATUS, 10)
    status = c.wait("SYS_STATUS")
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("Arm: System not initialised") is not None
    ready = c.wait(
        "SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK, 5
    )
    assert ready is not None
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


def test_it_takes_off_only_when_armed_guided_and_landed(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.wait_ready()
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) == M.MAV_RESULT_FAILED  # disarmed
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5) == M.MAV_RESULT_FAILED  # STABILIZE
    assert set_mode(c, GUIDED) == M.MAV_RESULT_ACCEPTED
    frame6 = c.int_(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=5)
    assert frame6 == M.MAV_RESULT_DENIED
    assert c.int_(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, z=5) == M.MAV_RESULT_ACCEPTED
    st = c.until(lambda s: s["relative_alt"] > 4.9, 5)
    assert st["mode"] == "GUIDED" and st["armed"]
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8) == M.MAV_RESULT_FAILED  # not landed


def test_it_ignores_position_targets_outside_guided_and_echoes_them_in_amsl(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    start = guided_in_air(c)
    lat, lon = start["lat"] + 0.0002, start["lon"]
    assert set_mode(c, LOITER) == M.MAV_RESULT_ACCEPTED
    target(c, lat, lon, 10)
    time.sleep(0.3)
    now = c.state()
    assert distance_m(now["lat"], now["lon"], start["lat"], start["lon"]) < 0.2
    assert set_mode(c, GUIDED) == M.MAV_RESULT_ACCEPTED
    target(c, lat, lon, 10)
    c.set_interval(M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 4)
    echo = c.wait("POSITION_TARGET_GLOBAL_INT")
    assert echo.coordinate_frame == M.MAV_FRAME_GLOBAL and abs(echo.alt - (HOME_ALT + 10)) < 0.01
    assert abs(echo.lat_int - int(lat * 1e7)) <= 1
    c.until(
        lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.3 and abs(s["relative_alt"] - 10) < 0.2, 10
    )


def test_it_abandons_a_takeoff_for_a_position_target(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.wait_ready()
    set_mode(c, GUIDED)
    c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20) == 0
    st = c.until(lambda s: s["relative_alt"] > 1.0, 3)
    target(c, st["lat"] + 0.0001, st["lon"], 3)
    st = c.until(lambda s: s["task"] == "goto", 2)
    c.until(lambda s: abs(s["relative_alt"] - 3) < 0.2 and s["ground_speed"] < 0.1, 10)


def test_nav_land_switches_to_land_and_disarms_with_the_sitl_texts(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    guided_in_air(c, 3.0)
    assert c.long(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert c.heartbeat().custom_mode == LAND
    st = c.until(lambda s: not s["armed"], 15)
    assert st["landed"] and st["landed_state"] == "on_ground"
    assert c.text("SIM Hit ground") is not None and c.text("Disarming motors") is not None
    assert not c.heartbeat().base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_legacy_set_mode_switches_without_an_ack(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.conn.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
    assert c.wait("HEARTBEAT", lambda m: m.custom_mode == GUIDED) is not None
    assert c.ack(M.MAV_CMD_DO_SET_MODE, timeout=0.3) is None
    assert set_mode(c, 99) == M.MAV_RESULT_FAILED


def test_rtl_climbs_to_rtl_alt_in_centimetres_and_lands_home(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    start = guided_in_air(c, 3.0)
    c.conn.mav.param_set_send(1, 1, b"RTL_ALT", 600.0, M.MAV_PARAM_TYPE_REAL32)
    assert c.wait("PARAM_VALUE", lambda m: m.param_id == "RTL_ALT").param_value == 600.0
    lat, lon = start["lat"], start["lon"] + 0.00015
    target(c, lat, lon, 3)
    c.until(lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.5, 8)
    assert c.long(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    assert c.heartbeat().custom_mode == RTL
    c.until(lambda s: s["relative_alt"] > 5.8, 6)
    st = c.until(lambda s: not s["armed"], 30)
    assert distance_m(st["lat"], st["lon"], start["home"]["lat"], start["home"]["lon"]) < 0.3


def test_condition_yaw_turns_relative_and_absolute(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    guided_in_air(c, 3.0)
    assert c.long(M.MAV_CMD_CONDITION_YAW, 90, 30, 1, 0) == M.MAV_RESULT_ACCEPTED
    c.until(lambda s: abs(s["heading"] - 90) < 1, 3)
    assert c.long(M.MAV_CMD_CONDITION_YAW, 45, 0, -1, 1) == M.MAV_RESULT_ACCEPTED
    c.until(lambda s: abs(s["heading"] - 45) < 1, 3)
    assert c.long(M.MAV_CMD_CONDITION_YAW, 400, 0, 1, 0) == M.MAV_RESULT_FAILED


def test_local_velocity_setpoints_stop_three_seconds_after_the_last(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    guided_in_air(c, 3.0)
    mask = 0b111 | 0b111000000 | (1 << 10) | (1 << 11)
    sent_at = c.state()["sim_time_s"]
    c.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask,
                                                  0, 0, 0, 0.0, 2.0, 0.0, 0, 0, 0, 0, 0)  # fmt: skip
    c.until(lambda s: s["velocity_ned"][1] > 1.9, 3)
    st = c.until(lambda s: s["ground_speed"] < 0.2, 5)
    assert 3.0 <= st["sim_time_s"] - sent_at < 5.5


def test_it_disarms_about_ten_seconds_after_arming_on_the_ground(stepped):
    # Stepped in sim time: with the simulator running freely, a loaded machine delays the arm's
    # ACK by whole sim seconds and the measured delay with it.
    s = stepped("ardupilot")
    s.run(3.5)  # past the boot readiness delay
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    armed_at = s.now
    assert s.v.armed
    assert s.run(15, lambda: not s.v.armed)
    assert 9.5 < s.now - armed_at < 11


def test_arming_in_rtl_fails_as_mode_not_armable(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.wait_ready()
    assert set_mode(c, RTL) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("Mode not armable") is not None


def test_streams_persist_across_tcp_reconnects(make_sim):
    sim, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 4)
    c.conn.close()
    from pymavlink import mavutil

    c.conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sim.vehicles[0].tcp.port}", source_system=255)
    assert c.wait("GLOBAL_POSITION_INT") is not None


def fly_east_guided(c, start: dict, metres: float = 60.0) -> None:
    """A GUIDED target ``metres`` east at 5 m/s (WPNAV_SPEED), then wait for full speed."""
    target(c, start["lat"], start["lon"] + metres / 84_000.0, start["relative_alt"])
    c.until(lambda s: s["ground_speed"] > 4.9 and abs(s["heading"] - 90) < 2, 20)


def test_a_target_at_the_current_spot_overshoots_and_turns_the_vehicle_around(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    start = guided_in_air(c)
    fly_east_guided(c, start)
    at = c.state()
    target(c, at["lat"], at["lon"], at["relative_alt"])  # "stop here", without a yaw
    # The farthest point from the target, over every poll until the vehicle is back: the moment
    # it stands still out there is too short for a poll on a busy host to catch for certain.
    farthest = 0.0

    def back_after_overshooting(s: dict) -> bool:
        nonlocal farthest
        gap = distance_m(at["lat"], at["lon"], s["lat"], s["lon"])
        farthest = max(farthest, gap)
        return farthest > 1.0 and gap < 0.5

    back = c.until(back_after_overshooting, 30)
    assert farthest > 4.0, farthest  # v²/2a at WPNAV_ACCEL 2.5 m/s²: 5 m
    assert abs((back["heading"] - 270 + 180) % 360 - 180) < 20  # it turned to fly back


def test_brake_stops_within_its_braking_distance_and_keeps_the_heading(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    start = guided_in_air(c)
    fly_east_guided(c, start)
    at = c.state()
    assert set_mode(c, 17) == M.MAV_RESULT_ACCEPTED  # BRAKE
    st = c.until(lambda s: s["ground_speed"] < 0.05, 10)
    stopped = distance_m(at["lat"], at["lon"], st["lat"], st["lon"])
    assert stopped < 2.5, stopped  # 25 / (2 * 7.5) = 1.7 m at BRAKE_MODE_DECEL_RATE
    assert abs(st["heading"] - at["heading"]) < 1 and st["mode"] == "BRAKE"
    time.sleep(0.3)
    assert distance_m(st["lat"], st["lon"], c.state()["lat"], c.state()["lon"]) < 0.1  # holds


def test_condition_yaw_goes_the_short_way_unless_told_the_direction(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    guided_in_air(c, 3.0)

    def turns(expected_deg: float, *params: float) -> None:
        """CONDITION_YAW ``params`` rotates the vehicle by ``expected_deg`` and stops there."""
        before = c.state()["yaw_turned_deg"]
        assert c.long(M.MAV_CMD_CONDITION_YAW, *params) == M.MAV_RESULT_ACCEPTED
        c.until(lambda s: abs(s["yaw_turned_deg"] - before - expected_deg) < 1, 15)
        time.sleep(0.3)
        assert c.state()["yaw_turned_deg"] - before == pytest.approx(expected_deg, abs=1)

    turns(-90, 270, 0, 0, 0)  # absolute 270 from north, direction 0: the short way
    turns(90, 0, 0, 1, 0)  # absolute 0 (from 270) clockwise
    turns(270, 270, 0, 1, 0)  # absolute 270 (from 0) clockwise: the long way
    turns(270, 270, 0, 1, 1)  # relative 270 clockwise
    turns(-300, 300, 0, -1, 1)  # relative 300 counter-clockwise


def test_a_refused_arm_reports_every_failing_check_at_once(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.wait_ready()
    assert set_mode(c, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert c.control(fault="health_fail", check="accel") == {"ok": True}
    assert c.control(fault="health_fail", check="gyro") == {"ok": True}
    c.drain()
    c.texts.clear()
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("Accels not healthy") is not None and c.text("Gyros not healthy") is not None


def test_arming_needs_the_ekf_which_then_announces_its_origin_and_home(make_sim):
    slow = replace(default_fleet(1, "ardupilot")[0], ready_after_s=8.0)
    # In real time: each phase of the readiness delay lasts seconds of wall time, so that a busy
    # host's slow replies still land in the phase they test (at 10x the first lasted 0.4 s).
    _, c = make_sim("ardupilot", "tcp", vehicles=(slow,), speedup=1.0)
    c.heartbeat()
    assert c.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5) == M.MAV_RESULT_ACCEPTED
    gpi = c.wait("GLOBAL_POSITION_INT")
    assert (gpi.lat, gpi.lon) == (0, 0)  # no EKF origin yet
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("Arm: System not initialised") is not None
    assert set_mode(c, GUIDED) == M.MAV_RESULT_ACCEPTED  # allowed before the EKF has a position
    c.until(lambda s: s["sim_time_s"] > 4.5)
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("PreArm: Need Position Estimate") is not None
    origin = c.wait("GPS_GLOBAL_ORIGIN", timeout=10)  # at 8 s of sim time: ~3.5 s from here
    assert origin is not None and origin.latitude == round(40.633490 * 1e7)
    assert c.wait("HOME_POSITION") is not None
    assert c.wait("GLOBAL_POSITION_INT").lat != 0
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
