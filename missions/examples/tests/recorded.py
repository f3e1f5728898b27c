"""What the example tests read of a mission: its outcome, and each drone's telemetry as the ground
recorded it for the mission (the bridge's history, one row per message here).

Tolerances: a command ends when the agent sees its target within 0.5 m (``acceptanceRadius``), and
the drone then hovers there for at least one telemetry period before its next command is sent, so
a recorded message lies within that radius plus the drift of one period of hovering: ``WAYPOINT_M``.
"""

from __future__ import annotations

from typing import Any

from agent.geo import haversine_m, ned_between
from agent.mavlink.vehicle import GlobalPosition
from missions.engine.api import Cause, MissionStatus, Outcome
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import Run, wait_for
from missions.examples import source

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


def apart(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Metres between two positions (``lat``/``lon``), horizontally."""
    return haversine_m(a["lat"], a["lon"], b["lat"], b["lon"])


def started(track: Track) -> dict[str, Any]:
    """The drone's position when the mission took it (on the ground, before it took off)."""
    return track[0]["position"]
