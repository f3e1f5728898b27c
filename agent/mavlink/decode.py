"""Turn the flight controller's MAVLink messages into :class:`VehicleState` snapshots.

Pure logic, no I/O: the link feeds it decoded pymavlink messages and publishes what it returns, and
tests feed it bytes. Unknown or invalid fields (MAVLink's UINT16_MAX / -1 sentinels) leave the
previous value instead of inventing one.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from agent.mavlink.modes import ModeName, copter_mode, px4_mode
from agent.mavlink.vehicle import Autopilot, GlobalPosition, VehicleState

MAV_MODE_FLAG_SAFETY_ARMED = 0x80
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_INVALID = 8

SENSOR_3D_GYRO = 0x01
SENSOR_3D_ACCEL = 0x02
SENSOR_3D_MAG = 0x04
SENSOR_GPS = 0x20
SENSOR_AHRS = 0x200000
SENSOR_PREARM_CHECK = 0x10000000

EKF_POS_HORIZ_REL = 8
EKF_POS_HORIZ_ABS = 16

#: SYS_STATUS sensor bit -> telemetry ``healthFail`` name (docs/messages.md).
_SENSOR_FAILURES = (
    (SENSOR_3D_GYRO, "gyrometer"),
    (SENSOR_3D_ACCEL, "accelerometer"),
    (SENSOR_3D_MAG, "magnetometer"),
    (SENSOR_AHRS, "level"),
)
#: GPS_RAW_INT.fix_type -> FIX_TYPES; STATIC (7) and PPP (8) are 3D fixes to an operator.
_FIX_NAMES = (
    "no_gps", "no_fix", "fix_2d", "fix_3d", "fix_dgps", "rtk_float", "rtk_fixed", "fix_3d", "fix_3d",
)  # fmt: skip
_LANDED_NAMES = ("unknown", "on_ground", "in_air", "taking_off", "landing")

UINT16_MAX = 0xFFFF

ModeNamer = Callable[[int], ModeName]


def autopilot_of(heartbeat_autopilot: int) -> Autopilot:
    """Which driver a HEARTBEAT.autopilot value calls for."""
    if heartbeat_autopilot == MAV_AUTOPILOT_PX4:
        return "px4"
    if heartbeat_autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return "ardupilot"
    return "unknown"


def default_mode_namer(autopilot: Autopilot) -> ModeNamer:
    if autopilot == "px4":
        return px4_mode
    if autopilot == "ardupilot":
        return copter_mode
    return lambda _mode: ModeName("unknown", False)


@dataclass
class _Sensors:
    present: int = 0
    enabled: int = 0
    health: int = 0
    seen: bool = False

    def failing(self, bit: int) -> bool:
        return bool(self.present & self.enabled & bit) and not self.health & bit


class StateDecoder:
    """Accumulates the latest value of every field and rebuilds the snapshot from them.

    ``mode_namer`` is the driver's: ArduPilot names GUIDED after what the agent is doing in it.
    """

    def __init__(self, autopilot: Autopilot = "unknown", mode_namer: ModeNamer | None = None):
        self.autopilot: Autopilot = autopilot
        self.mode_namer = mode_namer or default_mode_namer(autopilot)
        self.custom_mode: int | None = None
        self.base_mode = 0
        self._state = VehicleState(autopilot=autopilot)
        self._sensors = _Sensors()
        self._ekf_flags: int | None = None
        self._battery_status_seen = False
        self._heading_from_gpi = False
        #: Latest ATTITUDE (roll, pitch, yaw) in radians and LOCAL_POSITION_NED (x, y, z) in metres,
        #: kept for offboard "hold" setpoints; not part of the snapshot.
        self.attitude_rad: tuple[float, float, float] | None = None
        self.local_ned_m: tuple[float, float, float] | None = None
        #: GPS_GLOBAL_ORIGIN: where the autopilot's local NED frame is measured from.
        self.local_origin: GlobalPosition | None = None
        # The reader thread updates, drivers refresh the mode name: one writer at a time.
        self._lock = threading.RLock()

    @property
    def state(self) -> VehicleState:
        return self._state

    def set_autopilot(self, autopilot: Autopilot) -> None:
        """Fix the autopilot once the first HEARTBEAT identified it (drivers may then set a namer)."""
        with self._lock:
            self.autopilot = autopilot
            self.mode_namer = default_mode_namer(autopilot)
            self._state = replace(self._state, autopilot=autopilot)

    def set_connected(self, connected: bool) -> VehicleState:
        with self._lock:
            sessions = self._state.link_sessions + (connected and not self._state.connected)
            self._state = replace(self._state, connected=connected, link_sessions=sessions)
            return self._state

    def forget_home(self) -> VehicleState:
        """After a reboot the old home and local origin are stale until the autopilot sends new
        ones; the reboot also starts a new link session."""
        with self._lock:
            self.local_origin = None
            self.local_ned_m = None
            state = replace(self._state, home=None, link_sessions=self._state.link_sessions + 1)
            self._state = self._with_health(state)
            return self._state

    def refresh_mode(self) -> VehicleState:
        """Re-derive the mode name, e.g. when the driver's own view of GUIDED changed."""
        with self._lock:
            if self.custom_mode is not None:
                mode = self.mode_namer(self.custom_mode)
                self._state = replace(self._state, flight_mode=mode.name, manual=mode.manual)
            return self._state

    def update(self, msg: Any, now_s: float) -> VehicleState:
        """Fold one message from the autopilot into the snapshot and return the new snapshot."""
        handler = self._HANDLERS.get(msg.get_type())
        with self._lock:
            state = self._state
            if handler is not None:
                state = handler(self, msg, state)
            self._state = replace(state, last_message_monotonic_s=now_s)
            return self._state

    # --- per-message handlers ----------------------------------------------------------------------
    def _heartbeat(self, msg: Any, state: VehicleState) -> VehicleState:
        self.custom_mode = msg.custom_mode
        self.base_mode = msg.base_mode
        mode = self.mode_namer(msg.custom_mode)
        return replace(
            state,
            armed=bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
            flight_mode=mode.name,
            manual=mode.manual,
        )

    def _sys_status(self, msg: Any, state: VehicleState) -> VehicleState:
        self._sensors = _Sensors(
            present=msg.onboard_control_sensors_present,
            enabled=msg.onboard_control_sensors_enabled,
            health=msg.onboard_control_sensors_health,
            seen=True,
        )
        if not self._battery_status_seen:
            state = replace(
                state,
                battery_remaining=(
                    msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else state.battery_remaining
                ),
                battery_voltage_v=(
                    msg.voltage_battery / 1000.0
                    if msg.voltage_battery not in (UINT16_MAX, 0)
                    else state.battery_voltage_v
                ),
            )
        return self._with_health(state)

    def _battery_status(self, msg: Any, state: VehicleState) -> VehicleState:
        if msg.id != 0:
            return state
        self._battery_status_seen = True
        cells = [v for v in msg.voltages if v != UINT16_MAX]
        cells += [v for v in getattr(msg, "voltages_ext", ()) or () if v not in (0, UINT16_MAX)]
        return replace(
            state,
            battery_remaining=(
                msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else state.battery_remaining
            ),
            battery_voltage_v=sum(cells) / 1000.0 if cells else state.battery_voltage_v,
        )

    def _gps_raw_int(self, msg: Any, state: VehicleState) -> VehicleState:
        fix = _FIX_NAMES[msg.fix_type] if 0 <= msg.fix_type < len(_FIX_NAMES) else "no_fix"
        sats = msg.satellites_visible if msg.satellites_visible != 255 else 0
        return self._with_health(replace(state, gps_fix=fix, satellites=sats))

    def _global_position_int(self, msg: Any, state: VehicleState) -> VehicleState:
        if msg.lat == 0 and msg.lon == 0:
            return state  # no position estimate yet (ArduPilot sends zeros before the EKF origin)
        heading = state.heading_deg
        if msg.hdg != UINT16_MAX:
            heading = (msg.hdg / 100.0) % 360.0
            self._heading_from_gpi = True
        return replace(
            state,
            position=GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0),
            relative_alt_m=msg.relative_alt / 1000.0,
            velocity_ned_mps=(msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0),
            heading_deg=heading,
        )

    def _attitude(self, msg: Any, state: VehicleState) -> VehicleState:
        self.attitude_rad = (msg.roll, msg.pitch, msg.yaw)
        if self._heading_from_gpi:
            return state
        return replace(state, heading_deg=math.degrees(msg.yaw) % 360.0)

    def _local_position_ned(self, msg: Any, state: VehicleState) -> VehicleState:
        self.local_ned_m = (msg.x, msg.y, msg.z)
        return state

    def _gps_global_origin(self, msg: Any, state: VehicleState) -> VehicleState:
        self.local_origin = GlobalPosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        return state

    def _home_position(self, msg: Any, state: VehicleState) -> VehicleState:
        home = GlobalPosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        return self._with_health(replace(state, home=home))

    def _extended_sys_state(self, msg: Any, state: VehicleState) -> VehicleState:
        landed = msg.landed_state
        return replace(state, landed_state=_LANDED_NAMES[landed] if 0 <= landed < 5 else "unknown")

    def _ekf_status_report(self, msg: Any, state: VehicleState) -> VehicleState:
        self._ekf_flags = msg.flags
        return self._with_health(state)

    _HANDLERS: dict[str, Callable[[StateDecoder, Any, VehicleState], VehicleState]] = {
        "HEARTBEAT": _heartbeat,
        "SYS_STATUS": _sys_status,
        "BATTERY_STATUS": _battery_status,
        "GPS_RAW_INT": _gps_raw_int,
        "GLOBAL_POSITION_INT": _global_position_int,
        "ATTITUDE": _attitude,
        "LOCAL_POSITION_NED": _local_position_ned,
        "HOME_POSITION": _home_position,
        "GPS_GLOBAL_ORIGIN": _gps_global_origin,
        "EXTENDED_SYS_STATE": _extended_sys_state,
        "EKF_STATUS_REPORT": _ekf_status_report,
    }

    # --- derived fields ----------------------------------------------------------------------------
    def _with_health(self, state: VehicleState) -> VehicleState:
        """Recompute health failures and arming readiness from sensors, GPS, EKF and home."""
        sensors = self._sensors
        failures = [name for bit, name in _SENSOR_FAILURES if sensors.failing(bit)]
        has_3d_fix = state.gps_fix not in ("no_gps", "no_fix", "fix_2d")
        gps_ok = has_3d_fix and not sensors.failing(SENSOR_GPS)
        if self._ekf_flags is not None:
            local_ok = bool(self._ekf_flags & EKF_POS_HORIZ_REL)
            global_ok = bool(self._ekf_flags & EKF_POS_HORIZ_ABS)
        else:
            local_ok = global_ok = gps_ok
        if not local_ok:
            failures.append("levelPos")
        if not global_ok:
            failures.append("globalPos")
        if state.home is None:
            failures.append("homePos")
        prearm_ok = bool(sensors.health & SENSOR_PREARM_CHECK)
        if self.autopilot == "ardupilot":
            ready = sensors.seen and prearm_ok
        else:
            # PX4 reports the pre-arm bit too (since v1.14); older firmware leaves it absent.
            reported = bool(sensors.present & SENSOR_PREARM_CHECK)
            ready = sensors.seen and not failures and (prearm_ok or not reported)
        return replace(state, health_failures=tuple(failures), ready_to_arm=ready)
