"""Housekeeping answers as each firmware gives them (sim time: the simulator stepped by hand)."""

from __future__ import annotations

import struct

from agent.sim.params import INT8, PX4_PARAMS, REAL32, ParamStore
from agent.sim.tests.conftest import M

INT32 = M.MAV_PARAM_TYPE_INT32


def param_set(s, name: str, value: float, ptype: int) -> list:
    start = len(s.received)
    s.send(lambda mav: mav.param_set_send(1, 1, name.encode(), value, ptype))
    s.run(0.2)
    return [m for m in s.of_type("PARAM_VALUE", start) if m.param_id == name]


def test_px4_sends_int32_parameters_bytewise_and_ignores_a_set_of_the_wrong_type(stepped):
    s = stepped("px4")
    assert param_set(s, "COM_RC_IN_MODE", 4.0, REAL32) == []  # "param types mismatch": no reply
    echo = param_set(s, "COM_RC_IN_MODE", struct.unpack("<f", struct.pack("<i", 4))[0], INT32)
    assert echo and echo[-1].param_type == INT32
    assert struct.unpack("<i", struct.pack("<f", echo[-1].param_value))[0] == 4
    assert s.p.params["COM_RC_IN_MODE"] == 4
    assert param_set(s, "MIS_TAKEOFF_ALT", 4.5, REAL32)[-1].param_value == 4.5


def test_ardupilot_converts_a_set_to_the_parameters_own_type(stepped):
    s = stepped("ardupilot")
    echo = param_set(s, "DISARM_DELAY", 7.6, REAL32)[-1]
    assert (echo.param_type, echo.param_value) == (INT8, 8.0)
    assert param_set(s, "DISARM_DELAY", 1000.0, REAL32)[-1].param_value == 127.0  # clamped to INT8
    assert param_set(s, "NO_SUCH_PARAM", 1.0, REAL32) == []


def test_a_fleet_file_override_is_stored_in_the_parameters_type():
    store = ParamStore(PX4_PARAMS, bytewise=True, overrides={"MAV_SYS_ID": 3.4})
    assert store.values["MAV_SYS_ID"] == 3.0 and store.wire_value("MAV_SYS_ID") != 3.0


def test_request_message_and_intervals_are_answered_per_firmware(stepped):
    px4, ap = stepped("px4"), stepped("ardupilot")
    for msg_id in (
        M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
        M.MAVLINK_MSG_ID_ALTITUDE,
        M.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
    ):
        assert px4.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 200_000) == M.MAV_RESULT_ACCEPTED
    assert (
        ap.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_RC_CHANNELS, 200_000)
        == M.MAV_RESULT_ACCEPTED
    )
    assert ap.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ALTITUDE, 200_000) == M.MAV_RESULT_DENIED
    assert "No ap_message for mavlink id (141)" in ap.texts()
    assert px4.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SIMSTATE, 200_000) == M.MAV_RESULT_FAILED
    px4.run(3.0)  # past the boot readiness delay (ALTITUDE needs an estimate)
    ap.run(1.0)
    assert (
        px4.of_type("ALTITUDE") and px4.of_type("ESTIMATOR_STATUS") and px4.of_type("NAV_CONTROLLER_OUTPUT")
    )
    assert ap.of_type("RC_CHANNELS")
    assert not px4.of_type("RC_CHANNELS")  # PX4 without an RC sends none
    start = len(px4.received)
    assert px4.long(M.MAV_CMD_REQUEST_MESSAGE, 300) == M.MAV_RESULT_ACCEPTED  # PROTOCOL_VERSION
    assert any(m.get_type() == "UNKNOWN_300" for m in px4.received[start:])  # not in pymavlink's dialect
    assert ap.long(M.MAV_CMD_REQUEST_MESSAGE, 300) == M.MAV_RESULT_FAILED
    assert px4.long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_FLIGHT_INFORMATION) == M.MAV_RESULT_ACCEPTED
    assert ap.long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MISSION_CURRENT) == M.MAV_RESULT_ACCEPTED
    assert px4.long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MISSION_CURRENT) == M.MAV_RESULT_DENIED


def test_ardupilot_data_stream_all_turns_on_about_30_message_types_and_reports_its_fence(stepped):
    s = stepped("ardupilot")
    s.run(3.5)
    start = len(s.received)
    s.send(lambda mav: mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 4, 1))
    s.run(2.0)
    types = {m.get_type() for m in s.received[start:]} - {"HEARTBEAT", "STATUSTEXT", "PARAM_VALUE"}
    assert len(types) >= 25, sorted(types)
    status = s.of_type("SYS_STATUS", start)[-1]
    fence = M.MAV_SYS_STATUS_GEOFENCE
    assert status.onboard_control_sensors_present & fence  # FENCE_TYPE set
    assert status.onboard_control_sensors_health & fence  # never breached: MAVProxy says no breach
    assert not status.onboard_control_sensors_enabled & fence  # FENCE_ENABLE 0


def test_px4_autopilot_version_carries_the_git_hash_in_binary(stepped):
    s = stepped("px4")
    start = len(s.received)
    assert s.long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    ver = s.of_type("AUTOPILOT_VERSION", start)[-1]
    assert ver.flight_sw_version == (1 << 24) | (15 << 16) | (2 << 8) | 255
    assert struct.unpack("<Q", bytes(ver.flight_custom_version))[0] == 0x5D4C3B2A1F9E8D7C
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE


def test_timesync_home_and_set_home(stepped):
    for autopilot, denied_home in (("px4", M.MAV_RESULT_ACCEPTED), ("ardupilot", M.MAV_RESULT_FAILED)):
        s = stepped(autopilot, ready_after_s=60.0)
        s.send(lambda mav: mav.timesync_send(0, 42))
        sync = [m for m in s.of_type("TIMESYNC") if m.ts1 == 42]
        assert sync and sync[-1].tc1 > 0
        assert s.long(M.MAV_CMD_GET_HOME_POSITION) == denied_home  # no home before a position
    s = stepped("ardupilot")
    s.run(3.5)
    assert s.long(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
    lat, lon = s.v.frame.to_global(10.0, 0.0)
    assert s.long(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, 20.0) == M.MAV_RESULT_ACCEPTED
    assert abs(s.v.home_n - 10.0) < 0.2 and s.v.home_alt == 20.0  # COMMAND_LONG's float32 latitude


def test_a_reboot_drops_the_link_and_boots_again_but_not_while_armed(stepped):
    for autopilot, refused in (("px4", M.MAV_RESULT_DENIED), ("ardupilot", M.MAV_RESULT_FAILED)):
        s = stepped(autopilot)
        s.run(3.5)
        assert s.long(M.MAV_CMD_DO_SET_MODE, 1, 4) is not None
        assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == M.MAV_RESULT_ACCEPTED
        assert s.long(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == refused
        assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == M.MAV_RESULT_ACCEPTED
        booted = s.v.boot_time
        assert s.long(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_ACCEPTED
        assert s.run(5, lambda s=s, b=booted: s.v.boot_time > b)
        start = len(s.received)
        s.run(2.0)
        beat = s.of_type("HEARTBEAT", start)
        assert beat, "no heartbeat after the reboot"


def test_motor_test_as_each_firmware_allows_it(stepped):
    px4, ap = stepped("px4"), stepped("ardupilot")
    ap.run(3.5)
    throttle_percent = M.MOTOR_TEST_THROTTLE_PERCENT
    assert (
        px4.long(M.MAV_CMD_DO_MOTOR_TEST, 1, M.MOTOR_TEST_THROTTLE_PWM, 1200, 1, 0)
        == M.MAV_RESULT_UNSUPPORTED
    )
    assert px4.long(M.MAV_CMD_DO_MOTOR_TEST, 1, throttle_percent, 10, 5, 0) == M.MAV_RESULT_DENIED  # > 3 s
    assert px4.long(M.MAV_CMD_DO_MOTOR_TEST, 1, throttle_percent, 10, 2, 0) == M.MAV_RESULT_ACCEPTED
    assert ap.long(M.MAV_CMD_DO_MOTOR_TEST, 2, throttle_percent, 10, 2, 0) == M.MAV_RESULT_ACCEPTED
    assert "starting motor test" in ap.texts()
    start = len(ap.received)
    ap.send(lambda mav: mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 36, 0, 0, 0, 0, 0, 0))
    servo = ap.of_type("SERVO_OUTPUT_RAW", start)[-1]
    assert (servo.servo1_raw, servo.servo2_raw) == (1000, 1150)
    ap.run(2.5)
    assert "finished motor test" in ap.texts()
