"""Completion rules of the status tracker (docs/reference.md, what the agent does with a command).

The flight controller only acknowledges that it accepted a command; whether the manoeuvre is done
is decided here from :class:`VehicleState` snapshots, identically for PX4 and ArduPilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agent import geo
from agent.control.commands import OFFBOARD_WITH_TARGET, Command, OffboardSetpoint
from agent.control.targets import Reference
from agent.mavlink.vehicle import GlobalPosition, VehicleState

#: A turn is done when the heading is this close to its target, degrees.
TURN_TOLERANCE_DEG = 2.0
#: A turn is flown in equal steps no larger than this, each an absolute heading: both firmwares
#: turn the shortest way to an absolute heading, so a step must stay well below 180 degrees.
MAX_TURN_STEP_DEG = 120.0
#: The next step is sent when the heading is this close to the current one, so the vehicle keeps
#: turning; the next heading is then at most MAX_TURN_STEP_DEG + this away, still the short way.
TURN_STEP_LEAD_DEG = 30.0
#: A goto/move queued during a takeoff starts once the climb reaches this fraction of the target
#: (ArduPilot abandons a takeoff when it receives a position target, see the ArduPilot notes).
QUEUED_START_FRACTION = 0.95
#: A land/return finishes at the disarm that follows touchdown (the log reads "Auto disarmed",
#: then "Finish land"); if the autopilot never disarms by itself it finishes after this long on
#: the ground (PX4 COM_DISARM_LAND may be off; ArduPilot disarms ~2 s after touchdown).
ON_GROUND_SETTLE_S = 10.0
#: Below this relative altitude, with an unknown landed state, the vehicle counts as on the ground.
AIRBORNE_MIN_RELATIVE_ALT_M = 1.0


@dataclass
class Tracked:
    """A command the tracker watches until it finishes, is cancelled or stops."""

    command: Command
    #: goto / move / position_ned: where it must arrive.
    target: GlobalPosition | None = None
    #: takeoff: relative altitude to reach.
    target_relative_alt_m: float | None = None
    #: turn: heading to reach.
    target_heading_deg: float | None = None
    #: turn: the absolute heading of each step (the last is ``target_heading_deg``), and the one
    #: the autopilot was last sent.
    turn_steps: tuple[float, ...] = field(default_factory=tuple)
    turn_step: int = 0
    #: What the drone holds once this command finished: where later relative commands start.
    reference: Reference | None = None
    #: land/return: monotonic time the vehicle was first seen on the ground, armed.
    on_ground_since_s: float | None = None

    @property
    def name(self) -> str:
        return self.command.name

    @property
    def coords(self) -> dict[str, float] | None:
        """The target as the status's ``coords`` (docs/messages.md)."""
        if self.target is None:
            return None
        return {"lat": self.target.lat_deg, "lon": self.target.lon_deg, "alt": self.target.alt_amsl_m}

    @property
    def interrupted_state(self) -> str:
        """``stop`` for offboard commands without an end (velocity, attitude...), else ``cancel``."""
        if isinstance(self.command, OffboardSetpoint) and self.name not in OFFBOARD_WITH_TARGET:
            return "stop"
        return "cancel"

    @property
    def ends_on_landing(self) -> bool:
        return self.name in ("land", "return")

    @property
    def turn_heading_deg(self) -> float:
        """The heading of the turn step under way."""
        return self.turn_steps[self.turn_step]

    def next_turn_step(self, state: VehicleState) -> float | None:
        """The next step's heading once the current step is nearly reached, else None."""
        if self.turn_step + 1 >= len(self.turn_steps):
            return None
        error = geo.angle_difference_deg(state.heading_deg, self.turn_heading_deg)
        return self.turn_steps[self.turn_step + 1] if abs(error) <= TURN_STEP_LEAD_DEG else None


def turn_steps(start_heading_deg: float, by_deg: float) -> tuple[float, ...]:
    """Absolute headings that rotate from ``start_heading_deg`` by ``by_deg`` (clockwise positive,
    any size) in equal steps of at most MAX_TURN_STEP_DEG."""
    count = max(1, math.ceil(abs(by_deg) / MAX_TURN_STEP_DEG))
    step = by_deg / count
    return tuple(geo.normalize_deg(start_heading_deg + step * (i + 1)) for i in range(count))


def landed(state: VehicleState) -> bool:
    """Down and done: disarmed, or the autopilot reports being on the ground."""
    return not state.armed or state.landed_state == "on_ground"


def in_air(state: VehicleState) -> bool:
    """Armed and flying (an unknown landed state falls back on the relative altitude)."""
    if not state.armed:
        return False
    if state.landed_state == "unknown":
        return state.relative_alt_m > AIRBORNE_MIN_RELATIVE_ALT_M
    return state.landed_state != "on_ground"


def finished(tracked: Tracked, state: VehicleState, acceptance_radius_m: float, now_s: float) -> bool:
    """Whether ``tracked`` reached its end condition in ``state`` (``now_s``: monotonic time)."""
    if tracked.ends_on_landing:
        if not state.armed:
            return True
        if state.landed_state != "on_ground":
            tracked.on_ground_since_s = None
            return False
        if tracked.on_ground_since_s is None:
            tracked.on_ground_since_s = now_s
        return now_s - tracked.on_ground_since_s >= ON_GROUND_SETTLE_S
    if tracked.target_relative_alt_m is not None:
        return abs(state.relative_alt_m - tracked.target_relative_alt_m) <= acceptance_radius_m
    if tracked.target is not None:
        if state.position is None:
            return False
        return geo.distance_3d_m(state.position, tracked.target) <= acceptance_radius_m
    if tracked.target_heading_deg is not None:
        # Only the last step's heading counts: a turn of 360 degrees starts at its target.
        if tracked.turn_step < len(tracked.turn_steps) - 1:
            return False
        error = geo.angle_difference_deg(state.heading_deg, tracked.target_heading_deg)
        return abs(error) <= TURN_TOLERANCE_DEG
    return False


def climbed_enough_for_queued(tracked: Tracked, state: VehicleState) -> bool:
    """A takeoff far enough up that a queued goto/move may take over."""
    target = tracked.target_relative_alt_m
    return target is not None and state.relative_alt_m >= QUEUED_START_FRACTION * target
