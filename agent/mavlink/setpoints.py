"""Offboard setpoints (docs/messages.md) as the fields of the MAVLink messages that carry them.

Pure functions: a :class:`~agent.mavlink.driver.Setpoint` plus "where the vehicle is now" becomes a
:class:`LocalTarget` (SET_POSITION_TARGET_LOCAL_NED) or an :class:`AttitudeTarget`
(SET_ATTITUDE_TARGET). "Hold" values for omitted positions and angles are resolved once, when the
setpoint is given, so the streamed target does not creep with the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from agent.mavlink.driver import Setpoint

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_NED = 8

# POSITION_TARGET_TYPEMASK bits: set = ignore that field.
IGNORE_POSITION = 0x007
IGNORE_VELOCITY = 0x038
IGNORE_ACCELERATION = 0x1C0
IGNORE_YAW = 0x400
IGNORE_YAW_RATE = 0x800
# ATTITUDE_TARGET_TYPEMASK bits.
IGNORE_BODY_RATES = 0x07
IGNORE_ATTITUDE = 0x80

#: Thrust sent when an attitude setpoint names none: roughly a hover for a typical multicopter.
DEFAULT_THRUST = 0.5

SETPOINT_KINDS = ("position_ned", "velocity_ned", "velocity_body", "attitude", "attitude_rate")


@dataclass(frozen=True)
class LocalTarget:
    frame: int
    type_mask: int
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    yaw_rate_radps: float = 0.0


@dataclass(frozen=True)
class AttitudeTarget:
    type_mask: int
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    body_rates_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust: float = DEFAULT_THRUST


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a ZYX Euler rotation, angles in radians."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def _yaw_fields(sp: Setpoint) -> tuple[int, float, float]:
    """Type-mask bits and values for yaw: an angle if given, else a rate (0 = keep heading)."""
    if sp.yaw_deg is not None:
        return IGNORE_YAW_RATE, math.radians(sp.yaw_deg), 0.0
    return IGNORE_YAW, 0.0, math.radians(_or(sp.yaw_rate_dps, 0.0))


def encode_setpoint(
    sp: Setpoint,
    *,
    local_ned_m: tuple[float, float, float] | None,
    heading_deg: float,
) -> LocalTarget | AttitudeTarget:
    """The MAVLink target for ``sp``; ValueError when it cannot be built (unknown kind, no position)."""
    if sp.kind == "position_ned":
        missing = [a for a in (sp.north_m, sp.east_m, sp.down_m) if a is None]
        if missing and local_ned_m is None:
            raise ValueError("no local position yet to hold the omitted axes")
        here = local_ned_m or (0.0, 0.0, 0.0)
        yaw = math.radians(_or(sp.yaw_deg, heading_deg))
        return LocalTarget(
            frame=MAV_FRAME_LOCAL_NED,
            type_mask=IGNORE_VELOCITY | IGNORE_ACCELERATION | IGNORE_YAW_RATE,
            position_m=(_or(sp.north_m, here[0]), _or(sp.east_m, here[1]), _or(sp.down_m, here[2])),
            yaw_rad=yaw,
        )
    if sp.kind in ("velocity_ned", "velocity_body"):
        yaw_bits, yaw, yaw_rate = _yaw_fields(sp)
        if sp.kind == "velocity_ned":
            frame = MAV_FRAME_LOCAL_NED
            velocity = (_or(sp.north_mps, 0.0), _or(sp.east_mps, 0.0), _or(sp.down_mps, 0.0))
        else:
            frame = MAV_FRAME_BODY_NED
            velocity = (_or(sp.forward_mps, 0.0), _or(sp.right_mps, 0.0), _or(sp.down_mps, 0.0))
        return LocalTarget(
            frame=frame,
            type_mask=IGNORE_POSITION | IGNORE_ACCELERATION | yaw_bits,
            velocity_mps=velocity,
            yaw_rad=yaw,
            yaw_rate_radps=yaw_rate,
        )
    if sp.kind == "attitude":
        q = quaternion_from_euler(
            math.radians(_or(sp.roll_deg, 0.0)),
            math.radians(_or(sp.pitch_deg, 0.0)),
            math.radians(_or(sp.yaw_deg, heading_deg)),
        )
        return AttitudeTarget(IGNORE_BODY_RATES, quaternion=q, thrust=_or(sp.thrust, DEFAULT_THRUST))
    if sp.kind == "attitude_rate":
        rates = (
            math.radians(_or(sp.roll_rate_dps, 0.0)),
            math.radians(_or(sp.pitch_rate_dps, 0.0)),
            math.radians(_or(sp.yaw_rate_dps, 0.0)),
        )
        return AttitudeTarget(IGNORE_ATTITUDE, body_rates_radps=rates, thrust=_or(sp.thrust, DEFAULT_THRUST))
    raise ValueError(f"unknown setpoint kind {sp.kind!r}: expected one of {', '.join(SETPOINT_KINDS)}")


def hold_setpoint() -> Setpoint:
    """ "Stay here": a position setpoint whose every axis holds where the vehicle is."""
    return Setpoint(kind="position_ned")


def is_hold(sp: Setpoint) -> bool:
    """A position setpoint with no axis given: it holds where the vehicle is."""
    return sp.north_m is None and sp.east_m is None and sp.down_m is None


def shift_position(sp: Setpoint, by_ned_m: tuple[float, float, float]) -> Setpoint:
    """``sp`` with each given position axis moved by ``by_ned_m`` (omitted axes stay omitted)."""
    north, east, down = by_ned_m
    return replace(
        sp,
        north_m=None if sp.north_m is None else sp.north_m + north,
        east_m=None if sp.east_m is None else sp.east_m + east,
        down_m=None if sp.down_m is None else sp.down_m + down,
    )
