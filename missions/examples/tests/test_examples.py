"""The example missions (missions/examples/) but the fire trace (``test_fire_trace.py``) run end to
end through ``run_mission`` on the real stack (bridge, agents, simulated PX4 vehicles at 8x), and
each outcome is checked on the telemetry the ground recorded for the mission (``recorded.py``, which
also says how close to a waypoint a recorded message lies).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from typing import Any

import pytest

from agent.geo import body_to_ned
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import Run, wait_for
from missions.examples import names, source
from missions.examples.tests.recorded import SUCCESS, WAYPOINT_M, Track, apart, fly, ned, started, tracks

DRONES = 2
SPEEDUP = 8.0


def sweep(width: float, length: float, steps_across: int, steps_ahead: int) -> list[tuple[float, float]]:
    """The waypoints of a lawnmower sweep as (right, forward) metres of the drone's start and
    heading: legs across to the right then back, in ``steps_across`` stops, one step ahead
    between two legs."""
    points, right, forward = [], 0.0, 0.0
    for leg in range(steps_ahead + 1):
        if leg:
            forward += length / steps_ahead
            points.append((right, forward))
        for _ in range(steps_across):
            right += (width if leg % 2 == 0 else -width) / steps_across
            points.append((right, forward))
    return points


def assert_passes(
    track: Track, origin: dict[str, Any], heading_deg: float, waypoints: Iterable[tuple[float, float]]
) -> None:
    """The track passes each waypoint ((right, forward) of ``origin`` facing ``heading_deg``)
    within ``WAYPOINT_M``, in their order."""
    h = math.radians(heading_deg)
    positions = [ned(origin, m) for m in track]
    last = -1
    for right, forward in waypoints:
        north = forward * math.cos(h) - right * math.sin(h)
        east = forward * math.sin(h) + right * math.cos(h)
        gaps = [math.hypot(n - north, e - east) for n, e in positions]
        # The first pass after the last waypoint's: the nearest message overall could be a later
        # flight past the point (a replaced drone on its way home), which would hide what follows.
        index = next((i for i in range(last + 1, len(gaps)) if gaps[i] <= WAYPOINT_M), None)
        assert index is not None, (right, forward, min(gaps[last + 1 :], default=None))
        last = index


def landed_at(track: Track) -> tuple[float, float]:
    """(north, east) of its start where the drone came down: its last message above 1 m."""
    return ned(started(track), [m for m in track if m["position"]["relative_alt"] > 1][-1])


def test_every_example_compiles_under_the_sandbox_policy() -> None:
    from missions.engine.api import validate_source

    assert names() == ["fire_trace", "mapping", "synchronisation", "two_drones"]
    for name in names():
        assert validate_source(source(name)) == [], name
    with pytest.raises(ValueError, match="no parameter 'WIDE'"):
        source("mapping", WIDE="3 * m")


def test_mapping_flies_its_sweep_through_every_waypoint(fleet: FlyingFleet) -> None:
    # 40 m across, 20 m ahead, 2 stops per leg, 4 steps: 5 legs (the example's own area is 100 x 80 m)
    mission, _ = fly(fleet, "mapping", WIDTH="40 * m", LENGTH="20 * m")
    (drone_id, track), *others = tracks(fleet, mission).items()
    assert not others
    origin, heading = started(track), track[0]["heading"]
    assert_passes(track, origin, heading, sweep(40, 20, 2, 4))
    assert [t for t in mission.recorder.texts("main") if t.startswith("leg")] == [
        f"leg {n} of 5 by {drone_id}" for n in range(1, 6)
    ]
    flying = [m for m in track if m["position"]["relative_alt"] > 2]
    assert min(m["position"]["relative_alt"] for m in flying[5:-5]) == pytest.approx(5, abs=1.0)
    assert track[-1]["armed"] is False


def test_lazy_replacement_hands_the_sweep_to_a_fresh_drone(fleet: FlyingFleet) -> None:
    params = {"WIDTH": "40 * m", "LENGTH": "30 * m", "STEPS_AHEAD": "3", "REPLACE_BELOW": "0.4"}
    mission = Run(source("mapping", **params), fleet.client)
    first = mission.wait_log(lambda t: t.startswith("leg 2 of 4 by "), "the second leg").rsplit(" ", 1)[1]
    fleet.sim(first).fault(0, fault="battery_drop", fraction=0.35)
    outcome = mission.wait(240)
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, mission.recorder.texts())
    replaced = [t for t in mission.recorder.texts("main") if "replaced by" in t]
    (other,) = (d for d in fleet.ids if d != first)
    assert len(replaced) == 1, replaced
    assert re.fullmatch(rf"{first} at 3[0-5]% replaced by {other}", replaced[0]), replaced  # 35% and draining

    by_drone = tracks(fleet, mission)
    origin, heading = started(by_drone[first]), by_drone[first][0]["heading"]
    waypoints = sweep(40, 30, 2, 3)
    both = by_drone[first] + by_drone[other]  # the tired drone's track, then the fresh one's
    assert_passes(both, origin, heading, waypoints)
    # The tired drone flew the first waypoints (up to the second leg), the fresh one the last.
    assert_passes(by_drone[first], origin, heading, waypoints[:2])
    assert_passes(by_drone[other], origin, heading, waypoints[-3:])
    home = by_drone[first][-1]["home"]  # where it armed for this mission
    wait_for(lambda: fleet.sim(first).truth()["relative_alt"] < 0.3, "the tired drone down", 120)
    truth = fleet.sim(first).truth()
    assert apart(truth, home) < 2, truth


def offset(track: Track, right: float, forward: float) -> tuple[float, float]:
    """(north, east) of ``right``/``forward`` metres relative to the drone's heading at its start."""
    return body_to_ned(right, forward, track[0]["heading"])


def landed_near(track: Track, right: float, forward: float) -> None:
    """The drone came down ``right``/``forward`` of its start (as it faced at its start)."""
    north, east = offset(track, right, forward)
    end = landed_at(track)
    assert math.hypot(end[0] - north, end[1] - east) <= WAYPOINT_M, (end, north, east)


def moving(track: Track, goal: tuple[float, float]) -> tuple[int, int]:
    """When the drone left its start (its first message 0.5 m away) and reached ``goal`` (its
    first message within 0.5 m; (north, east) of its start), by the drone's timestamps."""
    gaps = [(m["timestamp"], ned(started(track), m)) for m in track]
    left = next(t for t, (n, e) in gaps if math.hypot(n, e) > 0.5)
    reached = next(t for t, (n, e) in gaps if math.hypot(n - goal[0], e - goal[1]) < 0.5)
    return left, reached


def assigned(mission: Run) -> list[str]:
    """The drones the mission was given, in the order its ``assign`` asked for them."""
    return [t.split()[1] for t in mission.recorder.texts("engine") if t.startswith("assigned ")]


def test_two_drones_take_off_move_and_land_together(fleet: FlyingFleet) -> None:
    mission, _ = fly(fleet, "two_drones", SPEED="2 * m / s")
    by_drone = tracks(fleet, mission)
    first, second = (by_drone[d] for d in assigned(mission))
    moves = []
    for track, (right, forward) in ((first, (0.0, 10.0)), (second, (-5.0, 0.0))):
        assert max(m["position"]["relative_alt"] for m in track) > 2.5
        assert track[-1]["armed"] is False
        landed_near(track, right, forward)
        moves.append(moving(track, offset(track, right, forward)))
    (first_left, first_reached), (second_left, second_reached) = moves
    # At once: each left before the other had arrived.
    assert first_left < second_reached and second_left < first_reached, moves


def test_the_synchronised_drone_starts_only_once_the_other_is_up(fleet: FlyingFleet) -> None:
    mission, _ = fly(fleet, "synchronisation")
    by_drone = tracks(fleet, mission)
    one, two = by_drone["drone01"], by_drone["drone02"]
    up = next(m["timestamp"] for m in one if m["position"]["relative_alt"] >= 4.5)  # takeoff(5 m) ended
    armed = next(m["timestamp"] for m in two if m["armed"])
    assert armed > up, (armed, up)
    assert all(m["position"]["relative_alt"] < 0.3 for m in two if m["timestamp"] <= up)
    # And each flew its zigzag: six legs across and ahead.
    landed_near(one, right=-6 * 12.0, forward=6 * 3.0)
    landed_near(two, right=6 * 30.0, forward=6 * 5.0)
