"""The example missions (missions/examples/) run end to end through ``run_mission`` on the real
stack (bridge, agents, simulated PX4 vehicles at 4x: at 8x the fire trace's readings lie too far
apart for its contour), and each outcome is checked on the telemetry the ground recorded for the
mission (the bridge's history, one row per message here).

Tolerances: a command ends when the agent sees its target within 0.5 m (``acceptanceRadius``), and
the drone then hovers there for at least one telemetry period before its next command is sent, so
a recorded message lies within that radius plus the drift of one period of hovering: 1.5 m.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterable
from typing import Any

import pytest

from agent.geo import angle_difference_deg, bearing_deg, body_to_ned, haversine_m, ned_between, offset_ned
from agent.mavlink.vehicle import GlobalPosition
from missions.engine.api import Cause, MissionStatus, Outcome
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import Run, wait_for
from missions.examples import names, source
from tests.support.present import present

DRONES = 2
SPEEDUP = 4.0
SUCCESS = (MissionStatus.FINISHED, Cause.SUCCESS)
#: How close a recorded message comes to a waypoint the drone stopped at (the module's docstring).
WAYPOINT_M = 1.5

Track = list[dict[str, Any]]


def fly(fleet: FlyingFleet, name: str, timeout_s: float = 240, **params: str) -> tuple[Run, Outcome]:
    mission = Run(source(name, **params), fleet.client)
    outcome = mission.wait(timeout_s)
    assert (outcome.status, outcome.cause) == SUCCESS, (outcome, mission.recorder.texts())
    return mission, outcome


def tracks(fleet: FlyingFleet, mission: Run) -> dict[str, Track]:
    """Each drone's recorded telemetry while the mission held it, once the ground has recorded
    everything up to the mission's end."""
    end_ms = mission.recorder.statuses[-1]["at_ms"]
    wait_for(lambda: all(fleet.recorded_after(d, end_ms) for d in fleet.ids), "the history written")
    by_drone: dict[str, Track] = {}
    for drone_id, message in fleet.recorded(mission.spec.mission_id):
        by_drone.setdefault(drone_id, []).append(message)
    return by_drone


def ned(origin: dict[str, Any], message: dict[str, Any]) -> tuple[float, float]:
    """(north, east) metres of a message's position from ``origin`` (a position)."""
    here, there = (GlobalPosition(p["lat"], p["lon"], p["alt"]) for p in (origin, message["position"]))
    north, east, _ = ned_between(here, there)
    return north, east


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


def apart(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Metres between two positions (``lat``/``lon``), horizontally."""
    return haversine_m(a["lat"], a["lon"], b["lat"], b["lon"])


def started(track: Track) -> dict[str, Any]:
    """The drone's position when the mission took it (on the ground, before it took off)."""
    return track[0]["position"]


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


#: The heat source: 60 °C at its centre, falling linearly to the 20 °C around it at 50 m, so the
#: 40 °C contour the fire trace follows is the circle of 25 m around it.
HEAT = {"radius": 50, "temp": 60}
ENVIRONMENT_C = 20
CONTOUR_M = 25.0
#: How far from the contour the trace may stray. Each step is 4 m with a turn decided on the
#: reading before it, so the drone zigzags across the contour; holding a circle of 25 m takes a
#: steady left turn of about 9° a step, which the controller (8° per °C) holds with the drone
#: about 1.2 °C cold, 1.4 m outside; and the trace begins where a reading first passed 37 °C,
#: up to 28.75 m out. Measured: see the assertions' messages (printed when the test passes).
CONTOUR_TOLERANCE_M = 4.0


def test_fire_trace_follows_the_40_degree_contour_around_the_heat_and_closes_its_loop(
    fleet: FlyingFleet,
) -> None:
    here = present(fleet.client.drone("drone01")).telemetry
    assert here is not None
    # The heat 26 m ahead and 20 m to the right of the drone: the search's first leg (to the
    # right) passes it 26 m away, crossing 37 °C on the way.
    north, east = body_to_ned(20.0, 26.0, here["heading"])
    position = here["position"]
    heat = offset_ned(GlobalPosition(position["lat"], position["lon"], position["alt"]), north, east)
    fleet.attach_temperature(
        "drone01",
        environment_c=ENVIRONMENT_C,
        heat_sources=[{"coords": {"lat": heat.lat_deg, "lon": heat.lon_deg}, **HEAT}],
        rate_ms=50,
    )
    mission, _ = fly(fleet, "fire_trace")
    texts = mission.recorder.texts("main")
    assert any(t.endswith("°C: tracing the 40 °C contour") for t in texts), texts
    traced = [t for t in texts if t.startswith("perimeter traced in ")]
    assert len(traced) == 1, texts
    begin = next(e["at_ms"] for e in mission.recorder.logs if "tracing" in e["text"])
    end = next(e["at_ms"] for e in mission.recorder.logs if e["text"].startswith("perimeter traced"))

    track = tracks(fleet, mission)["drone01"]
    trace = [m["position"] for m in track if begin <= m["timestamp"] <= end]
    centre = {"lat": heat.lat_deg, "lon": heat.lon_deg}
    ranges = [apart(p, centre) for p in trace]
    figures = f"{len(trace)} messages {min(ranges):.1f}-{max(ranges):.1f} m from the heat"
    figures += f", mean {sum(ranges) / len(ranges):.2f} m"
    assert all(abs(r - CONTOUR_M) <= CONTOUR_TOLERANCE_M for r in ranges), figures
    # Around the heat once: the bearing from the heat turns through a whole circle, less the arc
    # between the trace's start and the point within 5 m of it where the loop closed.
    bearings = [bearing_deg(heat.lat_deg, heat.lon_deg, p["lat"], p["lon"]) for p in trace]
    swept = sum(angle_difference_deg(a, b) for a, b in itertools.pairwise(bearings))
    assert abs(swept) >= 330, (swept, figures)
    assert apart(trace[0], trace[-1]) < 5 + WAYPOINT_M, figures  # closed within 5 m of its start
    assert track[-1]["armed"] is False
    assert apart(track[-1]["position"], track[-1]["home"]) < 2  # and flew home (where it armed)
    print(figures, f"swept {swept:.0f}°")
