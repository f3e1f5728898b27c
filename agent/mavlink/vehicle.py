"""What the agent knows about its vehicle: an immutable snapshot decoded from MAVLink.

The command core reads only this snapshot and the :class:`~agent.mavlink.driver.FlightController`
methods, never raw MAVLink, so completion tracking is the same for PX4 and ArduPilot. Every field
name carries its unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

Autopilot = Literal["px4", "ardupilot", "unknown"]


@dataclass(frozen=True)
class GlobalPosition:
    """A WGS84 position with its altitude above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class VehicleState:
    """One consistent view of the flight controller, rebuilt whenever a relevant message arrives."""

    connected: bool = False
    autopilot: Autopilot = "unknown"
    armed: bool = False
    #: MAVSDK-style name, one of ``agent.protocol.schemas.FLIGHT_MODES``.
    flight_mode: str = "unknown"
    #: True while the pilot's RC (a manual/assisted mode) is in control.
    manual: bool = False
    #: One of ``agent.protocol.schemas.LANDED_STATES``.
    landed_state: str = "unknown"
    position: GlobalPosition | None = None
    relative_alt_m: float = 0.0
    velocity_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Yaw, 0..360, clockwise from North.
    heading_deg: float = 0.0
    home: GlobalPosition | None = None
    battery_remaining: float | None = None  # 0..1
    battery_voltage_v: float | None = None
    #: One of ``agent.protocol.schemas.FIX_TYPES``.
    gps_fix: str = "no_gps"
    satellites: int = 0
    #: Names from ``agent.protocol.schemas.HEALTH_FAILURES``.
    health_failures: tuple[str, ...] = field(default_factory=tuple)
    #: The autopilot says it would accept an arm command now.
    ready_to_arm: bool = False
    #: Incremented at every link-up: first connection, reconnection, and a reboot detected from
    #: the boot time going backwards (which can be too quick for the heartbeat watchdog to see).
    link_sessions: int = 0
    #: Monotonic time (s) of the last message from the flight controller.
    last_message_monotonic_s: float = 0.0

    @property
    def speed_mps(self) -> float:
        """Norm of the NED velocity, as telemetry's ``speed``."""
        return math.sqrt(sum(v * v for v in self.velocity_ned_mps))
