"""The real simulator (``python -m agent.sim``) for the drivers' integration tests: the shared
process helper of tests/support, at a higher speed-up since no ROS 2 sits in between."""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml

from agent import geo
from agent.mavlink.driver import FlightController
from agent.mavlink.vehicle import GlobalPosition, VehicleState
from tests.support.fleet import Simulator

SPEEDUP = 10.0
#: Boot readiness delay of the drivers' test vehicle (sim seconds), far below the firmware's.
READY_AFTER_S = 3.0


#: PX4's offboard-loss failsafe (seconds of missed setpoints, sim time) at its default, 1 s.
PX4_OFFBOARD_LOSS_S = 1.0
#: Both firmwares disarm a vehicle left armed on the ground this long (PX4 COM_DISARM_PRFLT,
#: ArduPilot DISARM_DELAY), seconds.
AUTO_DISARM_S = 10

T = TypeVar("T")


def start_simulator(
    autopilot: str, *, speedup: float = SPEEDUP, seed: int = 1, ready_after_s: float = READY_AFTER_S
) -> Simulator:
    """The real simulator with one vehicle, on free loopback ports (both transports).

    The drivers stream setpoints by the wall clock (20 Hz), the simulated PX4 counts their loss in
    sim time: at 10x its 1 s ``COM_OF_LOSS_T`` (which both refuses and ends offboard control)
    would be 100 ms of wall time, two setpoints, and a busy test machine pausing the test process
    that long makes the vehicle fail over to Hold. The same holds for the automatic disarm of a
    vehicle armed on the ground: 10 s of sim time is 1 s of wall time between the arm's ACK and the
    takeoff, which a loaded machine exceeds (the takeoff then fails: disarmed). Scaled by the
    speed-up, these failsafes tolerate the same wall-clock gaps as the real autopilots do."""
    entry: dict[str, Any] = {"autopilot": autopilot, "ready_after_s": ready_after_s}
    if autopilot == "px4":
        entry["params"] = {
            "COM_OF_LOSS_T": PX4_OFFBOARD_LOSS_S * speedup,
            "COM_DISARM_PRFLT": AUTO_DISARM_S * speedup,
        }
    else:
        entry["params"] = {"DISARM_DELAY": min(127, round(AUTO_DISARM_S * speedup))}  # an INT8
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", prefix="sim-", delete=False) as config:
        yaml.safe_dump([{"simulator": entry}], config)
    try:
        return Simulator([autopilot], speedup=speedup, seed=seed, config=Path(config.name))
    finally:
        os.unlink(config.name)  # read at start-up


def wait_for(get_state: Callable[[], T], predicate: Callable[[T], bool], timeout_s: float, what: str) -> T:
    deadline = time.monotonic() + timeout_s
    state = get_state()
    while time.monotonic() < deadline:
        state = get_state()
        if predicate(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last state {state}")


def known(position: GlobalPosition | None) -> GlobalPosition:
    """A position the test relies on having (``VehicleState.position`` and ``home`` may be None)."""
    assert position is not None, "the vehicle has reported no position"
    return position


def offset(origin: GlobalPosition | None, north_m: float, east_m: float, up_m: float) -> GlobalPosition:
    origin = known(origin)
    lat = origin.lat_deg + math.degrees(north_m / 6_371_000.0)
    lon = origin.lon_deg + math.degrees(east_m / (6_371_000.0 * math.cos(math.radians(origin.lat_deg))))
    return GlobalPosition(lat, lon, origin.alt_amsl_m + up_m)


def distance_m(a: GlobalPosition | None, b: GlobalPosition | None) -> float:
    north, east, down = geo.ned_between(known(a), known(b))
    return math.sqrt(north * north + east * east + down * down)


def heading_error(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def ready(fc: FlightController) -> VehicleState:
    return wait_for(
        fc.state,
        lambda s: s.ready_to_arm and s.home is not None and s.position is not None,
        30.0,
        "ready to arm with home and position",
    )


def take_off(fc: FlightController, alt_m: float = 10.0) -> VehicleState:
    fc.arm()  # straight into takeoff: both autopilots disarm on their own when left on the ground
    fc.takeoff(alt_m)
    return wait_for(fc.state, lambda s: s.relative_alt_m >= alt_m * 0.95, 30.0, "takeoff altitude")


@dataclass
class Stop:
    """What the vehicle did after a stop was asked for, along its direction of travel (east)."""

    #: From the true position sampled just before the stop was sent to where it stood still.
    travelled_m: float
    farthest_m: float
    heading_change_deg: float
    #: The true state once it stood still.
    end: dict
    #: From where the simulated firmware began to hold (its ``hold_since``) to where it stood
    #: still: the braking itself, without the wall-clock delay of the command on a busy host.
    #: None when the firmware never began a hold after the stop was asked for.
    braked_m: float | None

    @property
    def flew_back_m(self) -> float:
        return self.farthest_m - self.travelled_m


def east_between(start: dict, end: dict) -> float:
    """Metres east of ``start`` ``end`` is (each with ``lat`` and ``lon``)."""
    return (end["lon"] - start["lon"]) * math.radians(1) * 6_371_000.0 * math.cos(math.radians(start["lat"]))


def stop_at_speed(
    sim: Simulator, fc: FlightController, stop: Callable[[], None], speed_mps: float = 5.0
) -> Stop:
    """Stop the vehicle (flying east at ``speed_mps``, facing east) with ``stop`` and watch it
    settle, from the simulator's ground truth."""
    wait_for(fc.state, lambda s: s.speed_mps > speed_mps - 0.2, 60, "full speed east")
    wait_for(sim.truth, lambda t: heading_error(t["heading"], 90.0) < 1.0, 30, "facing east")
    at = sim.truth()
    stop()
    farthest = worst_heading = 0.0
    quiet_since = None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        truth = sim.truth()
        east = east_between(at, truth)
        farthest = max(farthest, east)
        worst_heading = max(worst_heading, heading_error(truth["heading"], at["heading"]))
        if truth["ground_speed"] < 0.05:
            quiet_since = quiet_since or truth["sim_time_s"]
            if truth["sim_time_s"] - quiet_since > 2.0:
                held = truth["hold_since"]
                braked = None
                if held is not None and held["sim_time_s"] >= at["sim_time_s"]:
                    braked = east_between(held, truth)
                return Stop(east, farthest, worst_heading, truth, braked)
        else:
            quiet_since = None
        time.sleep(0.02)
    raise AssertionError(f"still moving 60 s after the stop: {sim.truth()}")
