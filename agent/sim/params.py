"""Typed parameters as each firmware declares them, and how PARAM_VALUE / PARAM_SET carry them.

A parameter has a MAVLink type (``MAV_PARAM_TYPE_*``) and a numeric value. The two firmwares put
integers on the wire differently, and clients decode them by the autopilot they talk to:

- **PX4** has INT32 and FLOAT parameters. An INT32 travels *bytewise*: its four bytes are copied
  into the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), so ``MAV_SYS_ID`` = 1 reads
  as 1.4e-45 to a client that forgets. A PARAM_SET whose ``param_type`` is not the parameter's own
  is ignored: PX4 logs "param types mismatch" on its console and sends no PARAM_VALUE.
- **ArduPilot** has INT8, INT16, INT32 and FLOAT parameters and sends the value converted to float
  (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST). It ignores ``param_type`` in a PARAM_SET, converts
  the value to the parameter's type (integers: rounded, clamped to the type's range) and echoes it.
- Both ignore a PARAM_SET of an unknown name or a non-finite value (no reply).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
REAL32 = M.MAV_PARAM_TYPE_REAL32
INT8 = M.MAV_PARAM_TYPE_INT8
INT16 = M.MAV_PARAM_TYPE_INT16
INT32 = M.MAV_PARAM_TYPE_INT32
#: Range of each integer type.
INT_RANGES = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(2**31), 2**31 - 1)}
TYPE_NAMES = {REAL32: "REAL32", INT8: "INT8", INT16: "INT16", INT32: "INT32"}


@dataclass(frozen=True)
class Param:
    """One parameter as the firmware declares it."""

    name: str
    default: float
    type: int = REAL32


class ParamError(ValueError):
    """A parameter override (fleet file) names no parameter or does not fit its type."""


def _bits_as_float(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", value))[0]


def _float_as_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


def _to_type(value: float, ptype: int) -> float:
    """``value`` as the firmware stores it in a parameter of ``ptype`` (ArduPilot's conversion)."""
    if ptype == REAL32:
        return float(struct.unpack("<f", struct.pack("<f", value))[0])
    lo, hi = INT_RANGES[ptype]
    return float(min(hi, max(lo, round(value))))


class ParamStore:
    """One vehicle's parameters: values in declaration order, their types, and the wire encoding.

    ``values`` is a plain dict name -> number, read by the personality for its limits
    (``params["RTL_ALT"]``); every write goes through :meth:`set_value` so types are kept.
    """

    def __init__(self, declared: Iterable[Param], bytewise: bool, overrides: Mapping[str, float]):
        self.bytewise = bytewise
        self.types: dict[str, int] = {}
        self.values: dict[str, float] = {}
        for p in declared:
            self.types[p.name] = p.type
            self.values[p.name] = _to_type(p.default, p.type)
        self.names = list(self.values)
        for name, value in overrides.items():
            self.override(name, value)

    def override(self, name: str, value: float) -> None:
        """A fleet file's ``params`` entry; an unknown name is declared REAL32 as the file asks."""
        if name not in self.types:
            self.types[name] = REAL32
            self.names.append(name)
        self.values[name] = _to_type(float(value), self.types[name])

    def index(self, name: str) -> int:
        return self.names.index(name)

    def wire_value(self, name: str) -> float:
        """The float PARAM_VALUE carries for ``name``."""
        value, ptype = self.values[name], self.types[name]
        if self.bytewise and ptype != REAL32:
            return _bits_as_float(int(value))
        return value

    def decode_set(self, name: str, raw: float, raw_type: int) -> float | None:
        """The value a PARAM_SET asks for, or None when the firmware ignores it."""
        ptype = self.types.get(name)
        if ptype is None or not math.isfinite(raw):
            return None
        if self.bytewise:
            if raw_type != ptype:
                return None  # "param types mismatch": no reply
            return float(_float_as_bits(raw)) if ptype != REAL32 else raw
        return _to_type(raw, ptype)

    def set_value(self, name: str, value: float) -> None:
        self.values[name] = _to_type(value, self.types[name])


PX4_PARAMS = (
    Param("MAV_SYS_ID", 1, INT32),
    Param("SYS_AUTOSTART", 10040, INT32),
    Param("SYS_HITL", 0, INT32),
    Param("CAL_ACC0_ID", 1310988, INT32),
    Param("CAL_GYRO0_ID", 1310988, INT32),
    Param("CAL_MAG0_ID", 197388, INT32),
    Param("COM_RC_IN_MODE", 1, INT32),
    Param("COM_ARM_WO_GPS", 0, INT32),
    Param("COM_MOT_TEST_EN", 1, INT32),
    Param("NAV_DLL_ACT", 0, INT32),
    Param("NAV_RCL_ACT", 2, INT32),
    Param("MIS_TAKEOFF_ALT", 2.5),
    Param("RTL_RETURN_ALT", 60.0),
    Param("RTL_DESCEND_ALT", 30.0),
    Param("RTL_LAND_DELAY", 0.0),
    Param("COM_DISARM_LAND", 2.0),
    Param("COM_DISARM_PRFLT", 10.0),
    Param("COM_OF_LOSS_T", 1.0),
    Param("MPC_XY_CRUISE", 5.0),
    Param("MPC_XY_VEL_MAX", 12.0),
    Param("MPC_ACC_HOR", 3.0),
    Param("MPC_JERK_AUTO", 4.0),
    Param("MPC_Z_VEL_MAX_UP", 3.0),
    Param("MPC_Z_VEL_MAX_DN", 1.5),
    Param("MPC_TKO_SPEED", 1.5),
    Param("MPC_LAND_SPEED", 0.7),
    Param("MPC_LAND_ALT2", 5.0),
    Param("MPC_YAWRAUTO_MAX", 45.0),
    Param("MPC_YAW_MODE", 0, INT32),
    Param("NAV_ACC_RAD", 2.0),
    Param("NAV_MC_ALT_RAD", 0.8),
)

ARDUPILOT_PARAMS = (
    Param("SYSID_THISMAV", 1, INT16),
    Param("SYSID_MYGCS", 255, INT16),
    Param("RTL_ALT", 1500, INT32),
    Param("RTL_ALT_FINAL", 0, INT16),
    Param("RTL_LOIT_TIME", 5000, INT32),
    Param("RTL_SPEED", 0, INT16),
    Param("RTL_CLIMB_MIN", 0, INT16),
    Param("WPNAV_SPEED", 500.0),
    Param("WPNAV_SPEED_UP", 250.0),
    Param("WPNAV_SPEED_DN", 150.0),
    Param("WPNAV_ACCEL", 250.0),
    Param("WPNAV_RADIUS", 200.0),
    Param("PILOT_SPEED_UP", 250, INT16),
    Param("LAND_SPEED", 50, INT16),
    Param("LAND_ALT_LOW", 1000, INT16),
    Param("DISARM_DELAY", 10, INT8),
    Param("ATC_SLEW_YAW", 6000.0),
    Param("WP_YAW_BEHAVIOR", 2, INT8),
    Param("GUID_TIMEOUT", 3.0),
    Param("AUTO_OPTIONS", 0, INT32),
    Param("MIS_RESTART", 0, INT8),
    Param("ARMING_CHECK", 1, INT32),
    Param("FS_THR_ENABLE", 1, INT8),
    Param("FENCE_ENABLE", 0, INT8),
    Param("FENCE_TYPE", 7, INT8),
    Param("FENCE_ACTION", 1, INT8),
    Param("FENCE_ALT_MAX", 100.0),
    Param("FENCE_RADIUS", 300.0),
    Param("TERRAIN_ENABLE", 1, INT8),
    Param("BATT_MONITOR", 4, INT8),
    Param("FRAME_CLASS", 1, INT8),
    Param("FRAME_TYPE", 1, INT8),
)
