"""Decoding of SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET, shared by both personalities.

type_mask bits follow POSITION_TARGET_TYPEMASK / ATTITUDE_TARGET_TYPEMASK; body frames rotate by the
current yaw; offset frames add to the current position.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.personalities.base import finite

M = mavlink

POS_IGNORE = 0b111
VEL_IGNORE = 0b111000
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11


def apply_local_ned(v, msg, timeout_s: float) -> bool:
    """Fly a SET_POSITION_TARGET_LOCAL_NED; False when it asks for nothing we can do."""
    mask = msg.type_mask
    frame = msg.coordinate_frame
    k = v.kin
    body = frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
    c, s = math.cos(k.yaw), math.sin(k.yaw)
    yaw = None if mask & YAW_IGNORE or not finite(msg.yaw) else msg.yaw
    yaw_rate = None if mask & YAW_RATE_IGNORE or not finite(msg.yaw_rate) else msg.yaw_rate
    if mask & POS_IGNORE != POS_IGNORE:
        x, y, z = msg.x, msg.y, msg.z
        if not (finite(x) and finite(y) and finite(z)):
            return False
        if body:
            x, y = x * c - y * s, x * s + y * c
        if frame in (M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED):
            x, y, z = k.n + x, k.e + y, k.d + z
        v.goto_local(x, y, v.frame.alt0 - z, None, yaw if yaw is not None else k.yaw)
        return True
    if mask & VEL_IGNORE != VEL_IGNORE:
        vx, vy, vz = msg.vx, msg.vy, msg.vz
        if not (finite(vx) and finite(vy) and finite(vz)):
            return False
        if body:
            vx, vy = vx * c - vy * s, vx * s + vy * c
        v.set_velocity(vx, vy, vz, yaw, yaw_rate, timeout_s)
        return True
    if yaw is not None or yaw_rate is not None:
        v.set_velocity(0.0, 0.0, 0.0, yaw, yaw_rate, timeout_s)
        return True
    return False


def apply_attitude(v, msg) -> None:
    w, x, y, z = msg.q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    mask = msg.type_mask
    yaw_rate = None if mask & 0b100 else msg.body_yaw_rate
    if mask & 0b10000000:  # attitude ignored: rates only
        roll = pitch = 0.0
        yaw_arg = None
    else:
        yaw_arg = yaw if yaw_rate is None else None
    thrust = 0.5 if mask & 0b1000000 else msg.thrust
    v.set_attitude(roll, pitch, yaw_arg, yaw_rate, thrust)
