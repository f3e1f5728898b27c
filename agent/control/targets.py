"""Where a goto, move or turn aims, from the state and from the last target reached.

Pure functions. A relative command (move, turn, a goto that keeps the altitude or the heading)
starts from the :class:`Reference`, the target and heading the last finished command left the drone
at on purpose, when there is one. Starting from the drone's measured position instead would add
each arrival's error (a takeoff finishes within the acceptance radius of its altitude, 0.5 m short
while still climbing) to every later target: a sequence of moves would drift by that much each time.
"""

from __future__ import annotations

from dataclasses import dataclass

from agent import geo
from agent.control import commands as c
from agent.mavlink.driver import Setpoint
from agent.mavlink.vehicle import GlobalPosition, VehicleState

#: Below this horizontal distance "face the target" keeps the heading: the bearing is noise.
FACE_TARGET_MIN_DISTANCE_M = 1.0


class TargetError(ValueError):
    """The command cannot be aimed; the message is the failure's reason."""


@dataclass(frozen=True)
class Reference:
    """What the last finished command left the drone holding: the target it reached (None when it
    was no position, e.g. a turn after a cancel) and the heading it was told to keep."""

    position: GlobalPosition | None
    heading_deg: float


def start_of(state: VehicleState, reference: Reference | None) -> tuple[GlobalPosition, float]:
    """Where and facing where a relative command starts: the reference where it has one, else
    the drone's position and heading. TargetError without a position."""
    position = reference.position if reference is not None else None
    position = position or state.position
    if position is None:
        raise TargetError("no position fix")
    heading = state.heading_deg if reference is None else reference.heading_deg
    return position, heading


def goto_target(
    cmd: c.Goto | c.Move, state: VehicleState, reference: Reference | None
) -> tuple[GlobalPosition, float]:
    """The target position (AMSL) and yaw of a goto or move. A target below the home altitude is
    refused: it would fly the drone into the ground near home (AMSL altitudes are easy to confuse
    with relative ones)."""
    start, heading = start_of(state, reference)
    if isinstance(cmd, c.Goto):
        alt = start.alt_amsl_m if cmd.alt_amsl_m is None else cmd.alt_amsl_m
        target = GlobalPosition(cmd.lat_deg, cmd.lon_deg, alt)
        yaw = heading if cmd.yaw_deg is None else geo.normalize_deg(cmd.yaw_deg)
        if cmd.face_target:
            here = state.position or start
            if (
                geo.haversine_m(here.lat_deg, here.lon_deg, cmd.lat_deg, cmd.lon_deg)
                >= FACE_TARGET_MIN_DISTANCE_M
            ):
                yaw = geo.bearing_deg(here.lat_deg, here.lon_deg, cmd.lat_deg, cmd.lon_deg)
    else:
        north, east = geo.body_to_ned(cmd.right_m, cmd.forward_m, heading)
        target = geo.offset_ned(start, north, east, -cmd.up_m)
        yaw = heading
    home = state.home
    if home is not None and target.alt_amsl_m < home.alt_amsl_m:
        raise TargetError(
            f"target altitude {target.alt_amsl_m:.2f}m AMSL is below the home altitude "
            f"{home.alt_amsl_m:.2f}m AMSL"
        )
    return target, yaw


def position_ned_reference(sp: Setpoint, state: VehicleState) -> Reference | None:
    """Where a position_ned setpoint holds the drone: its axes are metres from home, an omitted one
    stays where the drone is; the yaw is the setpoint's or the current heading. None without home."""
    if state.home is None:
        return None
    north, east, down = geo.ned_between(state.home, state.position or state.home)
    target = geo.offset_ned(
        state.home,
        north if sp.north_m is None else sp.north_m,
        east if sp.east_m is None else sp.east_m,
        down if sp.down_m is None else sp.down_m,
    )
    return Reference(target, state.heading_deg if sp.yaw_deg is None else geo.normalize_deg(sp.yaw_deg))


def takeoff_reference(
    state: VehicleState, reference: Reference | None, relative_alt_m: float
) -> Reference | None:
    """What a takeoff leaves the drone holding: straight above where it stands, at its altitude."""
    if state.position is None or state.home is None:
        return None
    _, heading = start_of(state, reference)
    here = state.position
    return Reference(
        GlobalPosition(here.lat_deg, here.lon_deg, state.home.alt_amsl_m + relative_alt_m), heading
    )
