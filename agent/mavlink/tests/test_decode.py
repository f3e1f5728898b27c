"""MAVLink bytes from an autopilot decoded into VehicleState snapshots."""

from __future__ import annotations

from typing import Any

import pytest

from agent.mavlink.decode import StateDecoder, autopilot_of
from agent.mavlink.modes import COPTER_MODES, copter_mode, px4_custom_mode
from agent.mavlink.tests.mavbytes import autopilot_encoder, mavlink, roundtrip
from agent.mavlink.vehicle import GlobalPosition, VehicleState

ENC = autopilot_encoder()
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ALL_SENSORS = 0x1000_0000 | 0x20_0000 | 0x20 | 0x07


def feed(decoder: StateDecoder, *messages: Any) -> VehicleState:
    state = decoder.state
    for msg in roundtrip(*messages):
        state = decoder.update(msg, now_s=1.0)
    return state


def heartbeat(custom_mode: int, *, armed: bool = False, autopilot: int = mavlink.MAV_AUTOPILOT_PX4) -> Any:
    base = ARMED if armed else mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    return ENC.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, base, custom_mode, mavlink.MAV_STATE_STANDBY
    )


def sys_status(healthy: int = ALL_SENSORS, *, voltage_mv: int = 12_600, remaining: int = 87) -> Any:
    return ENC.sys_status_encode(
        ALL_SENSORS, ALL_SENSORS, healthy, 0, voltage_mv, -1, remaining, 0, 0, 0, 0, 0, 0
    )


def gps(fix_type: int, sats: int = 10) -> Any:
    return ENC.gps_raw_int_encode(0, fix_type, 0, 0, 0, 0, 0, 0, 0, sats)


def home(alt_m: float = 8.0) -> Any:
    return ENC.home_position_encode(473977420, 85455940, round(alt_m * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)


def test_it_detects_the_autopilot_from_the_heartbeat_field() -> None:
    assert autopilot_of(mavlink.MAV_AUTOPILOT_PX4) == "px4"
    assert autopilot_of(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) == "ardupilot"
    assert autopilot_of(mavlink.MAV_AUTOPILOT_GENERIC) == "unknown"


@pytest.mark.parametrize(
    ("main", "sub", "name", "manual"),
    [
        (4, 1, "ready", False),
        (4, 2, "takeoff", False),
        (4, 3, "hold", False),
        (4, 4, "mission", False),
        (4, 5, "return_to_launch", False),
        (4, 6, "land", False),
        (4, 8, "follow_me", False),
        (6, 0, "offboard", False),
        (1, 0, "manual", True),
        (2, 0, "altctl", True),
        (3, 0, "posctl", True),
        (5, 0, "acro", True),
        (7, 0, "stabilized", True),
        (8, 0, "rattitude", True),
        (4, 77, "unknown", False),
    ],
)
def test_it_names_px4_modes_as_mavsdk_does(main: int, sub: int, name: str, manual: bool) -> None:
    state = feed(StateDecoder("px4"), heartbeat(px4_custom_mode(main, sub)))
    assert (state.flight_mode, state.manual) == (name, manual)


def test_px4_custom_mode_packs_main_and_sub_in_the_high_bytes() -> None:
    assert px4_custom_mode(4, 3) == 0x03040000
    assert px4_custom_mode(6) == 0x00060000


@pytest.mark.parametrize(
    ("mode", "name", "manual"),
    [
        ("RTL", "return_to_launch", False),
        ("SMART_RTL", "return_to_launch", False),
        ("AUTO_RTL", "return_to_launch", False),
        ("LAND", "land", False),
        ("AUTO", "mission", False),
        ("LOITER", "posctl", True),
        ("POSHOLD", "posctl", True),
        ("ALT_HOLD", "altctl", True),
        ("STABILIZE", "stabilized", True),
        ("ACRO", "acro", True),
        ("BRAKE", "hold", False),
        ("FOLLOW", "follow_me", False),
        ("DRIFT", "unknown", True),
        ("SPORT", "unknown", True),
        ("FLOWHOLD", "unknown", True),
        ("CIRCLE", "unknown", False),
        ("GUIDED", "hold", False),
    ],
)
def test_it_names_ardupilot_copter_modes(mode: str, name: str, manual: bool) -> None:
    msg = heartbeat(COPTER_MODES[mode], autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    state = feed(StateDecoder("ardupilot"), msg)
    assert (state.flight_mode, state.manual) == (name, manual)


def test_guided_is_named_after_what_the_agent_does_in_it() -> None:
    guided = COPTER_MODES["GUIDED"]
    assert copter_mode(guided, offboard=True).name == "offboard"
    assert copter_mode(guided, taking_off=True).name == "takeoff"
    assert copter_mode(guided).name == "hold"


def test_it_reads_armed_from_the_safety_flag() -> None:
    decoder = StateDecoder("px4")
    assert feed(decoder, heartbeat(px4_custom_mode(4, 3), armed=True)).armed is True
    assert feed(decoder, heartbeat(px4_custom_mode(4, 3), armed=False)).armed is False


def test_healthy_sensors_with_a_fix_and_home_report_no_failures() -> None:
    state = feed(StateDecoder("px4"), sys_status(), gps(3), home())
    assert state.health_failures == ()
    assert state.ready_to_arm is True


def test_it_lists_unhealthy_sensors_by_their_telemetry_names() -> None:
    unhealthy = ALL_SENSORS & ~(0x02 | 0x04 | 0x20_0000)
    state = feed(StateDecoder("px4"), sys_status(unhealthy), gps(3), home())
    assert state.health_failures == ("accelerometer", "magnetometer", "level")
    assert state.ready_to_arm is False


def test_a_sensor_that_is_not_present_is_not_a_failure() -> None:
    msg = ENC.sys_status_encode(0x01, 0x01, 0x01, 0, 12_000, -1, 50, 0, 0, 0, 0, 0, 0)
    state = feed(StateDecoder("px4"), msg, gps(3), home())
    assert state.health_failures == ()


def test_no_fix_and_no_home_fail_position_checks() -> None:
    state = feed(StateDecoder("px4"), sys_status(), gps(1))
    assert state.health_failures == ("levelPos", "globalPos", "homePos")
    assert state.ready_to_arm is False


def test_ardupilot_readiness_is_the_prearm_bit_alone() -> None:
    decoder = StateDecoder("ardupilot")
    assert feed(decoder, sys_status(ALL_SENSORS & ~0x1000_0000), gps(3), home()).ready_to_arm is False
    assert feed(decoder, sys_status(ALL_SENSORS)).ready_to_arm is True


def test_ekf_flags_decide_position_health_when_reported() -> None:
    decoder = StateDecoder("ardupilot")
    feed(decoder, sys_status(), gps(3), home())
    state = feed(decoder, ENC.ekf_status_report_encode(8, 0, 0, 0, 0, 0))
    assert state.health_failures == ("globalPos",)


@pytest.mark.parametrize(
    ("fix_type", "name"),
    [
        (0, "no_gps"), (1, "no_fix"), (2, "fix_2d"), (3, "fix_3d"), (4, "fix_dgps"),
        (5, "rtk_float"), (6, "rtk_fixed"), (7, "fix_3d"), (8, "fix_3d"),
    ],
)  # fmt: skip
def test_it_names_gps_fix_types(fix_type: int, name: str) -> None:
    state = feed(StateDecoder("px4"), gps(fix_type, sats=12))
    assert (state.gps_fix, state.satellites) == (name, 12)


def test_unknown_satellite_count_reads_as_zero() -> None:
    assert feed(StateDecoder("px4"), gps(3, sats=255)).satellites == 0


def test_it_reads_battery_from_sys_status_until_battery_status_arrives() -> None:
    decoder = StateDecoder("px4")
    state = feed(decoder, sys_status(voltage_mv=12_600, remaining=87))
    assert state.battery_remaining == pytest.approx(0.87)
    assert state.battery_voltage_v == pytest.approx(12.6)
    cells = [4000, 4000, 4100] + [0xFFFF] * 7
    state = feed(decoder, ENC.battery_status_encode(0, 0, 0, 0, cells, -1, -1, -1, 55))
    assert state.battery_remaining == pytest.approx(0.55)
    assert state.battery_voltage_v == pytest.approx(12.1)
    state = feed(decoder, sys_status(voltage_mv=11_000, remaining=10))
    assert state.battery_remaining == pytest.approx(0.55)


def test_it_decodes_global_position_with_velocity_and_heading() -> None:
    msg = ENC.global_position_int_encode(1000, 473977420, 85455940, 18_300, 10_000, 300, -400, -50, 9_000)
    state = feed(StateDecoder("px4"), msg)
    assert state.position == GlobalPosition(47.397742, 8.545594, 18.3)
    assert state.relative_alt_m == pytest.approx(10.0)
    assert state.velocity_ned_mps == pytest.approx((3.0, -4.0, -0.5))
    assert state.speed_mps == pytest.approx(5.0249, abs=1e-3)
    assert state.heading_deg == pytest.approx(90.0)


def test_a_zero_position_is_no_position() -> None:
    msg = ENC.global_position_int_encode(1000, 0, 0, 0, 0, 0, 0, 0, 0xFFFF)
    assert feed(StateDecoder("ardupilot"), msg).position is None


def test_heading_falls_back_to_attitude_yaw_when_hdg_is_unknown() -> None:
    msg = ENC.global_position_int_encode(1000, 1, 1, 0, 0, 0, 0, 0, 0xFFFF)
    state = feed(StateDecoder("px4"), msg, ENC.attitude_encode(1000, 0, 0, -1.5707963, 0, 0, 0))
    assert state.heading_deg == pytest.approx(270.0)


def test_it_decodes_home_and_landed_state() -> None:
    decoder = StateDecoder("px4")
    assert feed(decoder, home(8.29)).home == GlobalPosition(47.397742, 8.545594, 8.29)
    names = []
    for landed in range(6):
        names.append(feed(decoder, ENC.extended_sys_state_encode(0, landed)).landed_state)
    assert names == ["unknown", "on_ground", "in_air", "taking_off", "landing", "unknown"]


def test_it_keeps_the_local_origin_apart_from_home() -> None:
    decoder = StateDecoder("ardupilot")
    feed(decoder, home(12.0), ENC.gps_global_origin_encode(473977000, 85455000, 8290, 0))
    assert decoder.local_origin == GlobalPosition(47.3977, 8.5455, 8.29)
    assert decoder.state.home == GlobalPosition(47.397742, 8.545594, 12.0)


def test_a_reboot_forgets_home_and_the_local_origin_until_new_ones_arrive() -> None:
    decoder = StateDecoder("px4")
    feed(decoder, sys_status(), gps(3), home(), ENC.gps_global_origin_encode(473977000, 85455000, 8290, 0))
    state = decoder.forget_home()
    assert state.home is None and decoder.local_origin is None
    assert "homePos" in state.health_failures


def test_the_mode_namer_is_consulted_again_on_refresh() -> None:
    offboard = {"on": False}
    decoder = StateDecoder("ardupilot", mode_namer=lambda mode: copter_mode(mode, offboard=offboard["on"]))
    feed(decoder, heartbeat(COPTER_MODES["GUIDED"], autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA))
    assert decoder.state.flight_mode == "hold"
    offboard["on"] = True
    assert decoder.refresh_mode().flight_mode == "offboard"


def test_px4_is_not_ready_while_its_prearm_bit_fails() -> None:
    state = feed(StateDecoder("px4"), sys_status(ALL_SENSORS & ~0x1000_0000), gps(3), home())
    assert state.health_failures == ()
    assert state.ready_to_arm is False
