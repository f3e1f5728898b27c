"""The contract between the agent's command core and a flight-controller driver.

A driver (``px4.py``, ``ardupilot.py``) speaks one autopilot's documented MAVLink interface; the core
(``agent/control``) applies the priority and completion rules (docs/agent.md) on top of it. Driver methods
send a command and return once the autopilot accepted it (COMMAND_ACK, or the mode change seen in
HEARTBEAT where the firmware sends no ACK). They never wait for the manoeuvre to finish: completion
is the core's job, from :class:`VehicleState` snapshots. A refusal raises :class:`CommandRejected`
whose ``reason`` becomes the ``failure`` status's reason.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

from agent.mavlink.vehicle import VehicleState


class DriverError(Exception):
    """Base of everything a driver raises."""


class NotConnected(DriverError):
    """No flight controller is talking to us right now."""


class CommandRejected(DriverError):
    """The autopilot refused, or did not acknowledge in time; ``reason`` is short and human."""

    def __init__(self, operation: str, reason: str):
        self.operation = operation
        self.reason = reason
        super().__init__(f"{operation}: {reason}")


@dataclass(frozen=True)
class Setpoint:
    """An offboard setpoint, streamed by the driver until replaced or offboard stops.

    ``kind`` is one of position_ned, velocity_ned, velocity_body, attitude, attitude_rate and the
    fields are the command's parameters (docs/messages.md) in their units: metres, m/s, degrees,
    deg/s, thrust 0..1.
    ``None`` means "no demand on this axis" (0 for velocities and rates, hold for positions/angles).
    """

    kind: str
    north_m: float | None = None
    east_m: float | None = None
    down_m: float | None = None
    north_mps: float | None = None
    east_mps: float | None = None
    down_mps: float | None = None
    forward_mps: float | None = None
    right_mps: float | None = None
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    roll_rate_dps: float | None = None
    pitch_rate_dps: float | None = None
    yaw_rate_dps: float | None = None
    thrust: float | None = None


@dataclass(frozen=True)
class GlobalTarget:
    """Where goto flies: AMSL altitude, yaw in degrees (``None`` keeps the heading), speed in m/s
    (``None`` keeps the autopilot's cruise speed)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    yaw_deg: float | None = None
    speed_mps: float | None = None


#: Called by the driver from its I/O thread with each new snapshot.
StateListener = Callable[[VehicleState], None]
#: Called with (severity, text) for every STATUSTEXT, e.g. ArduPilot's "PreArm: ..." reasons.
TextListener = Callable[[int, str], None]


class FlightController(ABC):
    """One connected autopilot. Methods are thread-safe and block at most ``ack_timeout_s``."""

    @abstractmethod
    def start(self) -> None:
        """Open the link and start the I/O thread; returns at once."""

    @abstractmethod
    def wait_connected(self, timeout_s: float) -> bool:
        """Block until the first heartbeat identified the autopilot (and streams were requested)."""

    @abstractmethod
    def close(self) -> None:
        """Stop the I/O thread and close the link."""

    @abstractmethod
    def state(self) -> VehicleState:
        """The latest snapshot."""

    @abstractmethod
    def add_listener(self, on_state: StateListener, on_text: TextListener | None = None) -> None:
        """Subscribe to snapshots and status texts."""

    @abstractmethod
    def arm(self) -> None: ...

    @abstractmethod
    def disarm(self) -> None: ...

    @abstractmethod
    def takeoff(self, relative_alt_m: float) -> None:
        """Climb to ``relative_alt_m`` above home and hold there."""

    @abstractmethod
    def land(self) -> None: ...

    @abstractmethod
    def return_to_launch(self, min_relative_alt_m: float) -> None:
        """Climb to at least ``min_relative_alt_m`` above home, fly home, land."""

    @abstractmethod
    def goto(self, target: GlobalTarget) -> None:
        """Fly to ``target`` and hold there (PX4: DO_REPOSITION; ArduPilot: GUIDED setpoint)."""

    @abstractmethod
    def hold(self) -> None:
        """Stop and hold the current position (cancel)."""

    @abstractmethod
    def set_heading(self, heading_deg: float, clockwise: bool | None = None) -> None:
        """Turn in place to ``heading_deg`` (clockwise from North), holding position.

        PX4 turns the shortest way whatever ``clockwise`` says, so callers keep each call well
        within 180 degrees of the heading (the command core turns in steps); ArduPilot is also
        told the direction (None: the shortest way)."""

    @abstractmethod
    def start_offboard(self, setpoint: Setpoint | None = None) -> None:
        """Start streaming ``setpoint`` (or "hold here") and switch to offboard/guided control."""

    @abstractmethod
    def set_setpoint(self, setpoint: Setpoint) -> None:
        """Replace the streamed setpoint; offboard must be active."""

    @abstractmethod
    def stop_offboard(self) -> None:
        """Stop streaming and hold position in the autopilot's own hold mode."""
