"""Status and navigation messages beyond the core telemetry, one encoder per message id.

The ones a ground station asks for by SET_MESSAGE_INTERVAL or REQUEST_MESSAGE (SYSTEM_TIME,
FLIGHT_INFORMATION, RC_CHANNELS, SERVO_OUTPUT_RAW, NAV_CONTROLLER_OUTPUT, ALTITUDE,
ESTIMATOR_STATUS, MISSION_CURRENT …) or that ArduPilot's REQUEST_DATA_STREAM groups turn on. An
encoder that has nothing to report sends nothing, as the firmware does (no RC_CHANNELS on PX4
without an RC, no FENCE_STATUS without a fence). Which firmware knows which message is decided by
the personality.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.vehicle import Vehicle

M = mavlink
UINT16_MAX = 0xFFFF
NAN = math.nan
#: Wall-clock UNIX time of sim time 0, for SYSTEM_TIME and FLIGHT_INFORMATION.
EPOCH_S = time.time()
#: RC_CHANNELS of a SITL RC at rest: sticks centred, throttle low, the mode switch in slot 6.
RC_AT_REST = (1500, 1500, 1000, 1500, 1800, 1000, 1000, 1000) + (0,) * 10
MOTORS = 4
#: PWM of a motor under DO_MOTOR_TEST.
MOTOR_TEST_PWM = 1150


def _utc_us(v: Vehicle, sim_s: float) -> int:
    return int((EPOCH_S + sim_s) * 1e6)


def send_system_time(v: Vehicle) -> None:
    v.mav.system_time_send(_utc_us(v, v.now), v.time_boot_ms)


def send_flight_information(v: Vehicle) -> None:
    """Arming and takeoff times (UTC µs, 0 when not armed / not flown since the arm)."""
    armed = _utc_us(v, v.armed_at) if v.armed else 0
    takeoff = _utc_us(v, v.takeoff_at) if v.armed and math.isfinite(v.takeoff_at) else 0
    v.mav.flight_information_send(v.time_boot_ms, armed, takeoff, v.flights, 0)


def send_rc_channels(v: Vehicle) -> None:
    """A SITL RC (ArduPilot always; PX4 only while a pilot holds the sticks)."""
    if not (v.rc_active or v.personality.RC_ALWAYS):
        return
    v.mav.rc_channels_send(v.time_boot_ms, 16, *RC_AT_REST, 255)


def send_servo_output_raw(v: Vehicle) -> None:
    """Four motors: 1000 µs disarmed, idle on the ground, hover power in the air; a motor under
    test spins on its own."""
    pwm = 1000 if not v.armed else (1100 if v.landed else 1500)
    outputs = [pwm] * MOTORS + [0] * (16 - MOTORS)
    motor = v.personality.answers.motor_under_test()
    if 0 < motor <= MOTORS:
        outputs[motor - 1] = MOTOR_TEST_PWM
    v.mav.servo_output_raw_send(int(v.now * 1e6) & 0xFFFFFFFF, 0, *outputs)


def send_nav_controller_output(v: Vehicle) -> None:
    """Bearing and distance to the position target, altitude error (m, positive: too low)."""
    k = v.kin
    roll, pitch, _yaw = v.attitude()
    dn, de = k.t_n - k.n, k.t_e - k.e
    bearing = round(math.degrees(math.atan2(de, dn))) % 360 if math.hypot(dn, de) > 0.1 else 0
    dist = min(int(math.hypot(dn, de)), UINT16_MAX)
    v.mav.nav_controller_output_send(
        math.degrees(roll), math.degrees(pitch), round(v.heading_deg()) % 360, bearing, dist,
        k.d - k.t_d, 0.0, 0.0,
    )  # fmt: skip


def send_altitude(v: Vehicle) -> None:
    """PX4's ALTITUDE: AMSL, local (up from the origin), relative to home; no terrain estimate."""
    if not v.personality.ready():
        return
    amsl = v.alt_amsl
    v.mav.altitude_send(int(v.now * 1e6), amsl, amsl, -v.kin.d, v.relative_alt, NAN, NAN)


def send_estimator_status(v: Vehicle) -> None:
    """PX4's ESTIMATOR_STATUS: attitude and vertical flags always, horizontal ones with a position."""
    flags = M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_VERT | M.ESTIMATOR_POS_VERT_ABS
    if v.personality.has_position():
        flags |= (
            M.ESTIMATOR_VELOCITY_HORIZ
            | M.ESTIMATOR_POS_HORIZ_REL
            | M.ESTIMATOR_POS_HORIZ_ABS
            | M.ESTIMATOR_PRED_POS_HORIZ_REL
            | M.ESTIMATOR_PRED_POS_HORIZ_ABS
        )
    v.mav.estimator_status_send(int(v.now * 1e6), flags, 0.1, 0.1, 0.1, 0.05, 0.0, 0.0, 0.5, 0.8)


def send_mission_current(v: Vehicle) -> None:
    v.personality.mission.send_periodic()


def send_power_status(v: Vehicle) -> None:
    v.mav.power_status_send(5000, 0, M.MAV_POWER_STATUS_USB_CONNECTED)


def send_meminfo(v: Vehicle) -> None:
    v.mav.meminfo_send(0, UINT16_MAX, 131072)


def send_fence_status(v: Vehicle) -> None:
    """ArduPilot sends FENCE_STATUS only with the fence enabled; the simulator never breaches it."""
    if v.personality.fence_enabled():
        v.mav.fence_status_send(0, 0, M.FENCE_BREACH_NONE, 0, M.FENCE_MITIGATE_NONE)


SENDERS: dict[int, Callable[[Vehicle], None]] = {
    M.MAVLINK_MSG_ID_SYSTEM_TIME: send_system_time,
    M.MAVLINK_MSG_ID_FLIGHT_INFORMATION: send_flight_information,
    M.MAVLINK_MSG_ID_RC_CHANNELS: send_rc_channels,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: send_servo_output_raw,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: send_nav_controller_output,
    M.MAVLINK_MSG_ID_ALTITUDE: send_altitude,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: send_estimator_status,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: send_mission_current,
    M.MAVLINK_MSG_ID_POWER_STATUS: send_power_status,
    M.MAVLINK_MSG_ID_MEMINFO: send_meminfo,
    M.MAVLINK_MSG_ID_FENCE_STATUS: send_fence_status,
}
