"""PX4 personality over UDP: ACK results, custom modes, flight paths, offboard, auto-disarm, streams."""

from __future__ import annotations

import math
import struct
import time
from dataclasses import replace

from agent.mavlink.libevents import event_id
from agent.sim.config import default_fleet
from agent.sim.tests.conftest import READY_S, SPEEDUP, M, distance_m

NAN = math.nan
HOME_ALT = 8.2


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def armed_in_air(c, alt_rel: float = 5.0) -> dict:
    c.heartbeat()
    c.wait_ready()
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, HOME_ALT + alt_rel) == M.MAV_RESULT_ACCEPTED
    return c.until(lambda s: s["mode"] == "AUTO.LOITER" and s["relative_alt"] > alt_rel - 0.2, 5)


def test_it_identifies_as_px4_quadrotor(make_sim):
    _, c = make_sim("px4")
    hb = c.heartbeat()
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb.custom_mode == px4_mode(4, 3)  # boots in AUTO.LOITER (Hold)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_it_streams_telemetry_by_default(make_sim):
    _, c = make_sim("px4")
    for mtype in ("SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "BATTERY_STATUS",
                  "EXTENDED_SYS_STATE", "HOME_POSITION"):  # fmt: skip
        assert c.wait(mtype, timeout=3) is not None, mtype
    gpi = c.wait("GLOBAL_POSITION_INT")
    assert abs(gpi.lat / 1e7 - 40.633490) < 1e-6 and abs(gpi.alt / 1000 - HOME_ALT) < 0.01


def test_it_accepts_a_takeoff_while_disarmed_and_climbs_at_the_next_arm(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, HOME_ALT + 4) == M.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    st = c.state()
    assert st["mode"] == "AUTO.TAKEOFF" and st["landed"] and not st["armed"]
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    c.until(lambda s: s["relative_alt"] > 3.8, 6)


def test_it_refuses_a_takeoff_before_it_has_a_position(make_sim):
    slow = replace(default_fleet(1, "px4")[0], ready_after_s=60.0)
    _, c = make_sim("px4", vehicles=(slow,))
    c.heartbeat()
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.state()["mode"] == "AUTO.LOITER"


def test_it_sends_no_position_and_refuses_arming_until_the_estimator_is_ready(make_sim):
    slow = replace(default_fleet(1, "px4")[0], ready_after_s=8.0)
    # In real time: the checks before the estimator is ready get 8 s of wall time, whatever the
    # host's load (at 10x they had 0.8 s).
    _, c = make_sim("px4", vehicles=(slow,), speedup=1.0)
    c.heartbeat()
    assert c.set_interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 5) == M.MAV_RESULT_ACCEPTED
    c.drain()
    assert c.wait(["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HOME_POSITION"], timeout=0.3) is None
    assert c.wait("ATTITUDE") is not None  # the other streams flow
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert not c.wait("SYS_STATUS").onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    gpi = c.wait("GLOBAL_POSITION_INT", timeout=12)  # at 8 s of sim time
    assert gpi is not None and gpi.time_boot_ms >= 8000
    assert c.wait("HOME_POSITION", timeout=3) is not None
    result, origin = c.request(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    assert result == M.MAV_RESULT_ACCEPTED
    assert (origin.latitude, origin.altitude) == (round(40.633490 * 1e7), round(HOME_ALT * 1000))
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


def test_a_refused_arm_is_an_event_and_the_reasons_come_with_a_prearm_check_report(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    assert c.control(fault="health_fail", check="mag") == {"ok": True}
    c.until(lambda s: "mag" in s["failed_checks"])
    c.drain()
    c.texts.clear()
    c.events.clear()
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
    time.sleep(0.2)
    assert event_id("commander_arm_denied_resolve_failures") in c.event_ids()
    assert not [t for t in c.texts if "Arming denied" in t]  # v1.15: not as STATUSTEXT
    # The checks were reported when they changed; MAV_CMD_RUN_PREARM_CHECKS reports them again.
    c.events.clear()
    assert c.long(M.MAV_CMD_RUN_PREARM_CHECKS) == M.MAV_RESULT_ACCEPTED
    time.sleep(0.2)
    ids = c.event_ids()
    summary, mag = event_id("commander_arming_check_summary"), event_id("check_mag_no_data")
    assert ids[0] == summary and mag in ids and ids[-1] == event_id("commander_health_summary")
    event = next(e for e in c.events if e.id == mag)
    assert event.log_levels & 0x0F == 3  # error
    modes, _component, instance = struct.unpack_from("<IBB", event.arguments)
    assert (modes, instance) == (0xFFFFFFFF, 0)
    assert c.text("Preflight Fail: No valid data from Compass 0") is not None
    status = c.wait("SYS_STATUS")
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_MAG
    assert c.control(fault="health_fail", check="mag", clear=True) == {"ok": True}
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


def test_it_takes_off_to_mis_takeoff_alt_and_switches_to_hold(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == M.MAV_RESULT_ACCEPTED
    hb = c.heartbeat()
    assert hb.custom_mode == px4_mode(4, 2) and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    st = c.until(lambda s: s["mode"] == "AUTO.LOITER", 6)
    assert abs(st["relative_alt"] - 2.5) < 0.15
    assert c.heartbeat().custom_mode == px4_mode(4, 3)
    assert c.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_IN_AIR


def test_it_repositions_by_command_int_and_command_long(make_sim):
    _, c = make_sim("px4")
    start = armed_in_air(c)
    lat, lon = start["lat"] + 0.0002, start["lon"] + 0.0001
    result = c.int_(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL, -1, 1, 0, NAN, int(lat * 1e7), int(lon * 1e7), 20.0
    )
    assert result == M.MAV_RESULT_ACCEPTED
    st = c.until(
        lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.3 and abs(s["alt_amsl"] - 20) < 0.2, 8
    )
    assert st["mode"] == "AUTO.LOITER"
    # param4 yaw in radians; COMMAND_LONG carries degrees as floats.
    assert c.long(M.MAV_CMD_DO_REPOSITION, 3, 1, 0, math.pi / 2, start["lat"], start["lon"], 20) == 0
    st = c.until(lambda s: distance_m(s["lat"], s["lon"], start["lat"], start["lon"]) < 0.3, 8)
    c.until(lambda s: abs(s["heading"] - 90) < 2, 3)
    # Without the change-mode flag PX4 Commander answers UNSUPPORTED.
    assert c.long(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, NAN, lat, lon, 20) == M.MAV_RESULT_UNSUPPORTED


def fly_east(c, start: dict, metres: float = 60.0) -> tuple[float, float]:
    """Reposition ``metres`` east at 5 m/s and wait for full speed; returns the target."""
    lat, lon = start["lat"], start["lon"] + metres / 84_000.0
    assert c.long(M.MAV_CMD_DO_REPOSITION, 5, 1, 0, math.pi / 2, lat, lon, start["alt_amsl"]) == 0
    c.until(lambda s: s["ground_speed"] > 4.9 and abs(s["heading"] - 90) < 1, 15)
    return lat, lon


def test_switching_to_hold_does_not_stop_a_reposition(make_sim):
    _, c = make_sim("px4")
    start = armed_in_air(c)
    lat, lon = fly_east(c, start)
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 4, 3) == M.MAV_RESULT_ACCEPTED  # AUTO.LOITER
    c.until(lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.5, 20)


def test_a_reposition_to_nowhere_pauses_where_braking_ends_keeping_the_heading(make_sim):
    _, c = make_sim("px4")
    start = armed_in_air(c)
    lat, lon = fly_east(c, start)
    at = c.state()
    assert (
        c.int_(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL, -1, 1, 0, NAN, 0x7FFFFFFF, 0x7FFFFFFF, NAN) == 0
    )
    st = c.until(lambda s: s["ground_speed"] < 0.05, 10)
    stopped = distance_m(at["lat"], at["lon"], st["lat"], st["lon"])
    # MPC_ACC_HOR 3 m/s² and the 0.6 s delay of PX4's braking distance: 25/6 + 3 = 7.2 m at 5 m/s.
    assert 6.0 < stopped < 8.5, stopped
    assert abs(st["heading"] - 90) < 1 and st["mode"] == "AUTO.LOITER"
    assert distance_m(st["lat"], st["lon"], lat, lon) > 30
    assert (
        c.int_(M.MAV_CMD_DO_REPOSITION, 0, -1, 1, 0, NAN, 0x7FF80000, 0x7FF80000, NAN) == M.MAV_RESULT_DENIED
    )


def test_a_yaw_only_reposition_keeps_the_running_target(make_sim):
    _, c = make_sim("px4")
    start = armed_in_air(c)
    lat, lon = fly_east(c, start, 30.0)
    assert c.long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0.0, NAN, NAN, NAN) == 0
    c.until(lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.5 and abs(s["heading"]) < 2, 15)


def test_it_returns_at_least_ten_metres_above_home_then_lands_and_disarms(make_sim):
    sim, c = make_sim("px4")
    start = armed_in_air(c, 3.0)
    c.conn.mav.param_set_send(1, 1, b"RTL_RETURN_ALT", 4.0, M.MAV_PARAM_TYPE_REAL32)
    assert c.wait("PARAM_VALUE", lambda m: m.param_id == "RTL_RETURN_ALT").param_value == 4.0
    lat, lon = start["lat"] + 0.00015, start["lon"]
    assert c.long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, HOME_ALT + 3) == 0
    c.until(lambda s: distance_m(s["lat"], s["lon"], lat, lon) < 0.5, 8)
    assert c.long(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    assert c.heartbeat().custom_mode == px4_mode(4, 5)
    peak = 0.0
    st = c.state()
    while st["armed"]:
        peak = max(peak, st["relative_alt"])
        c.drain()
        st = c.state()
        assert sim.now < 200
    assert 9.8 < peak < 10.3  # PX4's minimum return altitude
    assert distance_m(st["lat"], st["lon"], start["home"]["lat"], start["home"]["lon"]) < 0.3
    assert st["landed"] and c.text("Disarmed by landing")


def test_it_lands_with_nav_land_and_disarms_about_16_s_after_the_command_from_5_m(make_sim):
    _sim, c = make_sim("px4")
    armed_in_air(c, 5.0)
    commanded = c.state()["sim_time_s"]
    assert c.long(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    st = c.until(lambda s: s["landed"], 10)
    assert st["armed"] and st["mode"] == "AUTO.LAND"
    # The land detector takes its time: the vehicle still says LANDING on the ground.
    assert st["landed_state"] == "landing"
    st = c.until(lambda s: not s["armed"], 15)
    assert 14.5 < st["sim_time_s"] - commanded < 17.5
    assert st["landed_state"] == "on_ground"


def test_it_disarms_ten_seconds_after_arming_if_it_never_takes_off(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    armed_at = c.state()["sim_time_s"]
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    st = c.until(lambda s: not s["armed"], 5)
    assert 9.5 < st["sim_time_s"] - armed_at < 11.0
    assert c.text("preflight disarming") is not None


def offboard_sim(make_sim):
    """A PX4 whose offboard-loss failsafe (COM_OF_LOSS_T, sim time) allows the same wall-clock gap
    between two setpoints as the real 1 s does: a busy test machine pausing this process for a
    tenth of a second must not end offboard."""
    vehicle = replace(default_fleet(1, "px4", ready_after_s=READY_S)[0], params={"COM_OF_LOSS_T": SPEEDUP})
    return make_sim("px4", vehicles=(vehicle,))


def test_it_refuses_offboard_without_setpoints_and_leaves_it_when_they_stop(make_sim):
    _, c = offboard_sim(make_sim)
    armed_in_air(c)
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    vel_only = 0b111 | 0b111000000 | (1 << 10) | (1 << 11)

    def send_velocity():
        c.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, vel_only,
                                                      0, 0, 0, 2.0, 0.0, 0.0, 0, 0, 0, 0, 0)  # fmt: skip

    send_velocity()
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED
    assert c.heartbeat().custom_mode == px4_mode(6)
    for _ in range(200):  # keep streaming (as a client must) until the vehicle flies the setpoint
        send_velocity()
        st = c.state()
        if st["velocity_ned"][0] > 1.9:
            break
        time.sleep(0.005)
    assert st["mode"] == "OFFBOARD" and st["velocity_ned"][0] > 1.9
    # Stop streaming: after COM_OF_LOSS_T PX4 holds and says so.
    st = c.until(lambda s: s["mode"] == "AUTO.LOITER", 3)
    assert c.text("offboard control lost") is not None
    c.until(lambda s: s["speed"] < 0.05, 5)


def test_it_flies_body_frame_velocity_in_offboard(make_sim):
    _, c = offboard_sim(make_sim)
    armed_in_air(c)
    c.long(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.pi / 2, NAN, NAN, NAN)  # face east
    c.until(lambda s: abs(s["heading"] - 90) < 1, 4)
    mask = 0b111 | 0b111000000 | (1 << 10) | (1 << 11)
    for _ in range(100):
        c.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_BODY_NED, mask,
                                                      0, 0, 0, 1.5, 0.0, 0.0, 0, 0, 0, 0, 0)  # fmt: skip
        if c.state()["mode"] != "OFFBOARD":
            c.long(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        st = c.state()
        if st["velocity_ned"][1] > 1.49:
            break
        time.sleep(0.01)
    assert st["velocity_ned"][1] > 1.49 and abs(st["velocity_ned"][0]) < 0.1  # forward = east


def test_it_does_not_support_condition_yaw(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    assert c.long(M.MAV_CMD_CONDITION_YAW, 90, 10, 1, 0) == M.MAV_RESULT_UNSUPPORTED


def test_it_refuses_manual_modes_without_rc_and_accepts_land_mode(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 3, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 4, 6) == M.MAV_RESULT_ACCEPTED
    assert c.heartbeat().custom_mode == px4_mode(4, 6)


def test_it_refuses_to_disarm_in_the_air_unless_forced(make_sim):
    _, c = make_sim("px4")
    armed_in_air(c, 3.0)
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.state()["armed"]


def test_it_honours_message_intervals_and_request_message(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    assert c.set_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0) == M.MAV_RESULT_ACCEPTED  # -1: off
    c.wait("HEARTBEAT")
    c.conn.recv_match(blocking=False)  # drain one
    while c.conn.recv_match(blocking=False):
        pass
    assert c.wait("GLOBAL_POSITION_INT", timeout=0.4) is None
    # 0 restores the default rate.
    assert c.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0) == 0
    assert c.wait("GLOBAL_POSITION_INT", timeout=1) is not None
    # 5 Hz of LOCAL_POSITION_NED, which is off by default; rates are in sim time (10x here).
    assert c.set_interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 5) == 0
    first = c.wait("LOCAL_POSITION_NED")
    msgs = [c.wait("LOCAL_POSITION_NED") for _ in range(5)]
    dt_ms = (msgs[-1].time_boot_ms - first.time_boot_ms) / 5
    assert 190 <= dt_ms <= 210
    result, ver = c.request(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == 0
    assert ver.flight_sw_version >> 24 == 1 and ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    # A message PX4 has no stream for is denied.
    assert c.long(M.MAV_CMD_REQUEST_MESSAGE, 9999) == M.MAV_RESULT_DENIED
