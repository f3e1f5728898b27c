"""Raw sensor and ArduPilot estimator messages, one encoder per message id.

What ArduPilot's REQUEST_DATA_STREAM groups stream besides the core telemetry: the IMUs and
barometers (RAW_IMU, SCALED_IMU2/3, SCALED_PRESSURE/2), VIBRATION, and ArduPilot's own AHRS, AHRS2,
SIMSTATE, WIND and TERRAIN_REPORT. Values are those of a vehicle at rest or in steady flight (1 g
down, no vibration, the standard atmosphere), enough for a ground station's displays and checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.vehicle import Vehicle

M = mavlink
GRAVITY_MG = -1000
#: Earth's field at mid latitudes in the body frame of a level vehicle facing north (mGauss).
MAG_MGAUSS = (220, 0, 420)
TEMPERATURE_CDEG = 2500


def _e7(deg: float) -> int:
    return round(deg * 1e7)


def pressure_hpa(alt_amsl: float) -> float:
    """Standard-atmosphere static pressure at ``alt_amsl`` metres."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl) ** 5.25588


def _imu(v: Vehicle) -> tuple[int, ...]:
    k = v.kin
    c, s = math.cos(k.yaw), math.sin(k.yaw)
    mag_n, mag_d = MAG_MGAUSS[0], MAG_MGAUSS[2]
    return 0, 0, GRAVITY_MG, 0, 0, int(k.yaw_rate * 1000), int(mag_n * c), int(-mag_n * s), mag_d


def send_raw_imu(v: Vehicle) -> None:
    v.mav.raw_imu_send(int(v.now * 1e6), *_imu(v), 0, TEMPERATURE_CDEG)


def send_scaled_imu2(v: Vehicle) -> None:
    v.mav.scaled_imu2_send(v.time_boot_ms, *_imu(v), TEMPERATURE_CDEG)


def send_scaled_imu3(v: Vehicle) -> None:
    v.mav.scaled_imu3_send(v.time_boot_ms, *_imu(v), TEMPERATURE_CDEG)


def send_scaled_pressure(v: Vehicle) -> None:
    v.mav.scaled_pressure_send(v.time_boot_ms, pressure_hpa(v.alt_amsl), 0.0, TEMPERATURE_CDEG, 0)


def send_scaled_pressure2(v: Vehicle) -> None:
    v.mav.scaled_pressure2_send(v.time_boot_ms, pressure_hpa(v.alt_amsl), 0.0, TEMPERATURE_CDEG, 0)


def send_vibration(v: Vehicle) -> None:
    v.mav.vibration_send(int(v.now * 1e6), 0.01, 0.01, 0.01, 0, 0, 0)


def send_simstate(v: Vehicle) -> None:
    """ArduPilot SITL's true state of the simulated vehicle."""
    roll, pitch, yaw = v.attitude()
    lat, lon = v.position()
    v.mav.simstate_send(roll, pitch, yaw, 0.0, 0.0, -9.81, 0.0, 0.0, v.kin.yaw_rate, _e7(lat), _e7(lon))


def send_ahrs(v: Vehicle) -> None:
    v.mav.ahrs_send(0.0, 0.0, 0.0, 0.0, 1.0, 0.001, 0.001)


def send_ahrs2(v: Vehicle) -> None:
    """ArduPilot's secondary attitude and position estimate (zeros before the estimator has one)."""
    roll, pitch, yaw = v.attitude()
    if v.personality.has_position():
        lat, lon = v.position()
        v.mav.ahrs2_send(roll, pitch, yaw, v.alt_amsl, _e7(lat), _e7(lon))
    else:
        v.mav.ahrs2_send(roll, pitch, yaw, 0.0, 0, 0)


def send_wind(v: Vehicle) -> None:
    v.mav.wind_send(v.wind_direction % 360.0, v.wind_speed, 0.0)


def send_terrain_report(v: Vehicle) -> None:
    """Flat terrain at the spawn altitude, every tile loaded (ArduPilot with TERRAIN_ENABLE)."""
    if not v.personality.params.get("TERRAIN_ENABLE"):
        return
    lat, lon = v.position()
    ground = v.cfg.alt
    v.mav.terrain_report_send(_e7(lat), _e7(lon), 100, ground, v.alt_amsl - ground, 0, 504)


SENDERS: dict[int, Callable[[Vehicle], None]] = {
    M.MAVLINK_MSG_ID_RAW_IMU: send_raw_imu,
    M.MAVLINK_MSG_ID_SCALED_IMU2: send_scaled_imu2,
    M.MAVLINK_MSG_ID_SCALED_IMU3: send_scaled_imu3,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: send_scaled_pressure,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE2: send_scaled_pressure2,
    M.MAVLINK_MSG_ID_VIBRATION: send_vibration,
    M.MAVLINK_MSG_ID_SIMSTATE: send_simstate,
    M.MAVLINK_MSG_ID_AHRS: send_ahrs,
    M.MAVLINK_MSG_ID_AHRS2: send_ahrs2,
    M.MAVLINK_MSG_ID_WIND: send_wind,
    M.MAVLINK_MSG_ID_TERRAIN_REPORT: send_terrain_report,
}
