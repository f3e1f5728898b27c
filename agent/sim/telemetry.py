"""Encoders for the telemetry messages, one function per MAVLink message id.

Each reads the vehicle's true state (and its personality for identity and modes) and sends through
the vehicle's pymavlink encoder, whose writer fans the bytes out to the vehicle's links.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.vehicle import Vehicle

M = mavlink
UINT16_MAX = 0xFFFF

#: SYS_STATUS sensor bit of each named health check (``health_fail`` fault).
CHECK_BITS = {
    "gyro": M.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    "accel": M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "mag": M.MAV_SYS_STATUS_SENSOR_3D_MAG,
    "baro": M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    "gps": M.MAV_SYS_STATUS_SENSOR_GPS,
    "motors": M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
    "rc": M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER,
    "ekf": M.MAV_SYS_STATUS_AHRS,
    "battery": M.MAV_SYS_STATUS_SENSOR_BATTERY,
}
SENSORS_PRESENT = 0
for _bit in CHECK_BITS.values():
    SENSORS_PRESENT |= _bit
PREARM_BIT = M.MAV_SYS_STATUS_PREARM_CHECK


def _e7(deg: float) -> int:
    return round(deg * 1e7)


def send_heartbeat(v: Vehicle) -> None:
    custom_mode, base_mode, system_status = v.personality.heartbeat_fields()
    v.mav.heartbeat_send(
        M.MAV_TYPE_QUADROTOR, v.personality.AUTOPILOT, base_mode, custom_mode, system_status, 3
    )


def send_sys_status(v: Vehicle) -> None:
    health = SENSORS_PRESENT
    for name in v.failed_checks():
        health &= ~CHECK_BITS[name]
    present = SENSORS_PRESENT | PREARM_BIT
    if not v.personality.arm_refusals():
        health |= PREARM_BIT
    b = v.battery
    v.mav.sys_status_send(
        present, present, health, 250, int(b.voltage_v * 1000), -1, int(b.fraction * 100), 0, 0, 0, 0, 0, 0
    )


def send_battery_status(v: Vehicle) -> None:
    b = v.battery
    cell_mv = int(b.voltage_v / b.cfg.cells * 1000)
    cells = [cell_mv if i < b.cfg.cells else UINT16_MAX for i in range(10)]
    v.mav.battery_status_send(
        0,
        M.MAV_BATTERY_FUNCTION_ALL,
        M.MAV_BATTERY_TYPE_LIPO,
        INT16_UNKNOWN,
        cells,
        -1,
        -1,
        -1,
        int(b.fraction * 100),
    )


INT16_UNKNOWN = 0x7FFF


def send_gps_raw_int(v: Vehicle) -> None:
    lat, lon = v.position()
    k = v.kin
    cog = int(math.degrees(math.atan2(k.ve, k.vn)) % 360 * 100) if k.ground_speed() > 0.2 else UINT16_MAX
    if v.gps_ok:
        v.mav.gps_raw_int_send(
            int(v.now * 1e6), 3, _e7(lat), _e7(lon), int(v.alt_amsl * 1000), 80, 120,
            int(k.ground_speed() * 100), cog, v.satellites,
        )  # fmt: skip
    else:
        v.mav.gps_raw_int_send(int(v.now * 1e6), 1, 0, 0, 0, UINT16_MAX, UINT16_MAX, 0, UINT16_MAX, 0)


def send_global_position_int(v: Vehicle) -> None:
    k = v.kin
    if not v.personality.has_position():
        # No estimate yet (booting) or no GPS: PX4 sends nothing, ArduPilot zeros.
        if v.personality.ZERO_POSITION_WITHOUT_ESTIMATE:
            v.mav.global_position_int_send(v.time_boot_ms, 0, 0, 0, 0, 0, 0, 0, int(v.heading_deg() * 100))
        return
    lat, lon = v.position()
    v.mav.global_position_int_send(
        v.time_boot_ms, _e7(lat), _e7(lon), int(v.alt_amsl * 1000), int(v.relative_alt * 1000),
        int(k.vn * 100), int(k.ve * 100), int(k.vd * 100), int(v.heading_deg() * 100) % 36000,
    )  # fmt: skip


def send_local_position_ned(v: Vehicle) -> None:
    if not v.personality.ready():
        return  # no local position before the estimator converged
    k = v.kin
    v.mav.local_position_ned_send(v.time_boot_ms, k.n, k.e, k.d, k.vn, k.ve, k.vd)


def send_attitude(v: Vehicle) -> None:
    k = v.kin
    c, s = math.cos(k.yaw), math.sin(k.yaw)
    fwd = k.air_n * c + k.air_e * s
    right = -k.air_n * s + k.air_e * c
    # A level-flight lean proportional to the air-relative speed: enough for a believable horizon.
    v.mav.attitude_send(v.time_boot_ms, 0.03 * right, -0.03 * fwd, math.atan2(s, c), 0.0, 0.0, k.yaw_rate)


def send_vfr_hud(v: Vehicle) -> None:
    k = v.kin
    throttle = 0 if k.on_ground else 50
    v.mav.vfr_hud_send(
        math.hypot(k.air_n, k.air_e), k.ground_speed(), int(v.heading_deg()), throttle, v.alt_amsl, -k.vd
    )


def send_home_position(v: Vehicle) -> None:
    if not v.personality.origin_set:
        return  # home is set at the first position estimate
    lat, lon = v.home_position()
    v.mav.home_position_send(
        _e7(lat), _e7(lon), int(v.home_alt * 1000), v.home_n, v.home_e, v.frame.alt0 - v.home_alt,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(v.now * 1e6),
    )  # fmt: skip


def send_extended_sys_state(v: Vehicle) -> None:
    v.mav.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, v.landed_state())


def send_ekf_status_report(v: Vehicle) -> None:
    flags = M.EKF_ATTITUDE | M.EKF_VELOCITY_VERT | M.EKF_POS_VERT_ABS
    if v.personality.has_position() and "ekf" not in v.failed_checks():
        flags |= (
            M.EKF_VELOCITY_HORIZ
            | M.EKF_POS_HORIZ_REL
            | M.EKF_POS_HORIZ_ABS
            | M.EKF_PRED_POS_HORIZ_REL
            | M.EKF_PRED_POS_HORIZ_ABS
        )
    v.mav.ekf_status_report_send(flags, 0.05, 0.05, 0.05, 0.05, 0.0)


def send_gps_global_origin(v: Vehicle) -> None:
    """The estimator's origin, which LOCAL_POSITION_NED is measured from (not home)."""
    if not v.personality.origin_set:
        return
    f = v.frame
    v.mav.gps_global_origin_send(_e7(f.lat0), _e7(f.lon0), int(f.alt0 * 1000), int(v.now * 1e6))


def send_position_target_global_int(v: Vehicle) -> None:
    v.personality.send_position_target()


def send_autopilot_version(v: Vehicle) -> None:
    v.personality.send_autopilot_version()


SENDERS: dict[int, Callable[[Vehicle], None]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: send_heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: send_sys_status,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: send_battery_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: send_gps_raw_int,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: send_global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: send_local_position_ned,
    M.MAVLINK_MSG_ID_ATTITUDE: send_attitude,
    M.MAVLINK_MSG_ID_VFR_HUD: send_vfr_hud,
    M.MAVLINK_MSG_ID_HOME_POSITION: send_home_position,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: send_extended_sys_state,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: send_ekf_status_report,
    M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: send_position_target_global_int,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: send_gps_global_origin,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: send_autopilot_version,
}
