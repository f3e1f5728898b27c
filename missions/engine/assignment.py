"""Which drone a mission gets: requirements, their priority, the pre-flight check, ties, and the
assignment loop that is atomic across missions.

Rules:

- requirements of one ``assign`` are served in priority order — drone ids first, then sensor sets
  (more sensors first), then the closest to a place, then any — so a request that only one drone can
  satisfy is not starved by one that many can; the result keeps the mission's argument order;
- among the drones that fit a requirement: the closest to the place for ``near``, else the one with
  the fewest sensors (keep the well-equipped drones free), then the highest battery, then the id;
- a drone must pass the pre-flight check (:func:`preflight`): free, not silent, a 3-D GPS fix, no
  failed health check, battery above the minimum, and commandable (not in error or manual mode);
  the most specific reason is the one given;
- one mission assigns at a time (a lock in Redis), so a multi-drone ``assign`` is all or nothing
  across missions, and the fleet bridge's assign request decides for each drone (it refuses one
  that is no longer assignable, and the next candidate is tried). If one requirement cannot be met,
  every drone taken by this ``assign`` is released again and the mission fails with
  ``requirements``, naming why each drone was refused.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TypeGuard

from redis.exceptions import LockError, RedisError

from agent.geo import haversine_m
from agent.protocol.schemas import DRONE_ID_PATTERN, FIX_TYPES
from fleet.bridge import keys
from fleet.client import BridgeTimeout, DroneView, FleetClient
from fleet.domain import errors as fleet_errors
from fleet.domain.descriptions import ALERT_TEXT
from fleet.domain.drone import UNAVAILABLE_STATES
from missions.engine.causes import Cause
from missions.engine.errors import FLEET_ERRORS, MissionAbort

#: GPS fixes good enough to fly a mission on (a 3-D fix or better).
FIX_3D = frozenset(FIX_TYPES[FIX_TYPES.index("fix_3d") :])
_DRONE_ID = re.compile(DRONE_ID_PATTERN)
_SENSOR = re.compile(r"^[a-z][a-z0-9_]{0,31}(?![\s\S])")
_PRIORITY = {"id": 0, "sensors": 1, "near": 2, "any": 3}
#: Reasons listed in a ``requirements`` failure, at most.
MAX_REASONS = 8
#: The lock every mission's assignment holds (in the fleet client's Redis), its expiry should
#: a worker die holding it, and how long a mission waits for its turn.
ASSIGN_LOCK = keys.MISSION_ASSIGN_LOCK
LOCK_TTL_S = 30.0
LOCK_WAIT_S = 30.0


@dataclass(frozen=True)
class Requirement:
    kind: str  # id | sensors | near | any
    drone_id: str | None = None
    sensors: tuple[str, ...] = ()
    lat: float | None = None
    lon: float | None = None

    def __str__(self) -> str:
        if self.kind == "id":
            return f"drone {self.drone_id}"
        if self.kind == "sensors":
            return f"a drone with {' and '.join(self.sensors)}"
        if self.kind == "near":
            return f"the drone closest to {self.lat:.6f}, {self.lon:.6f}"
        return "any drone"

    @classmethod
    def parse(cls, raw: object) -> Requirement:
        """A requirement from the sandbox's request; a malformed one can only come from a sandbox
        that escaped its code (the DSL builds them), so it is a ``security`` failure."""
        if not isinstance(raw, dict):
            raise _bad(raw)
        kind = raw.get("kind")
        if kind == "any" and set(raw) == {"kind"}:
            return cls("any")
        if (
            kind == "id"
            and set(raw) == {"kind", "id"}
            and isinstance(raw["id"], str)
            and _DRONE_ID.match(raw["id"])
        ):
            return cls("id", drone_id=raw["id"])
        if kind == "sensors" and set(raw) == {"kind", "sensors"} and isinstance(raw["sensors"], list):
            names = raw["sensors"]
            if names and all(isinstance(n, str) and _SENSOR.match(n) for n in names):
                return cls("sensors", sensors=tuple(sorted(set(names))))
        if kind == "near" and set(raw) == {"kind", "lat", "lon"}:
            lat, lon = raw["lat"], raw["lon"]
            if _finite(lat) and _finite(lon) and abs(lat) <= 90 and abs(lon) <= 180:
                return cls("near", lat=float(lat), lon=float(lon))
        raise _bad(raw)


def _finite(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _bad(raw: object) -> MissionAbort:
    return MissionAbort(Cause.SECURITY, f"the sandbox sent a malformed drone requirement: {str(raw)[:200]}")


def priority_order(requirements: list[Requirement]) -> list[int]:
    """Indices of ``requirements`` in the order they are served (stable within a kind)."""
    return sorted(
        range(len(requirements)),
        key=lambda i: (_PRIORITY[requirements[i].kind], -len(requirements[i].sensors)),
    )


def battery_of(view: DroneView) -> float | None:
    battery = (view.telemetry or {}).get("battery") or {}
    level = battery.get("remaining_percent")
    return float(level) if _finite(level) else None


def preflight(
    view: DroneView, *, mission_id: str, min_battery: float, now_ms: int, timeout_ms: int
) -> str | None:
    """Why the drone may not join a mission now, or None when it may."""
    drone, telem = view.drone, view.telemetry
    if drone.mission_id is not None and drone.mission_id != mission_id:
        return f"assigned to mission {drone.mission_id}"
    if drone.mission_id == mission_id:
        return "already held by this mission"
    if drone.timed_out or (drone.last_message_ms is not None and now_ms - drone.last_message_ms > timeout_ms):
        return "timed out (no message received recently)"
    if telem is None:
        return "has sent no telemetry yet"
    fix = (telem.get("gpsInfo") or {}).get("fixType")
    if fix not in FIX_3D:
        return f"no 3-D GPS fix ({fix or 'unknown'})"
    failures = telem.get("healthFail") or []
    if failures:
        return f"failed health checks: {', '.join(map(str, failures))}"
    battery = battery_of(view)
    if battery is None:
        return "reports no battery level"
    if battery <= min_battery:
        return f"battery {battery:.0%} is not above the pre-flight minimum of {min_battery:.0%}"
    if drone.state in UNAVAILABLE_STATES:
        alerts = ", ".join(ALERT_TEXT[e].lower() for e in drone.errors)
        return f"in state {drone.state}" + (f" ({alerts})" if alerts else "")
    return None


def fits(requirement: Requirement, view: DroneView) -> bool:
    if requirement.kind == "id":
        return view.drone.drone_id == requirement.drone_id
    if requirement.kind == "sensors":
        return set(requirement.sensors) <= set(view.drone.sensors)
    return True


def rank(requirement: Requirement, views: Iterable[DroneView]) -> list[DroneView]:
    """The drones that fit, best first (the module's tie rules)."""

    def ties(view: DroneView) -> tuple[int, float, str]:
        return (len(view.drone.sensors), -(battery_of(view) or 0.0), view.drone.drone_id)

    fitting = [v for v in views if fits(requirement, v)]
    if requirement.kind != "near":
        return sorted(fitting, key=ties)
    lat, lon = requirement.lat, requirement.lon
    assert lat is not None and lon is not None

    def away(view: DroneView) -> float:
        position = (view.telemetry or {}).get("position") or {}
        if not _finite(position.get("lat")) or not _finite(position.get("lon")):
            return math.inf
        return haversine_m(lat, lon, position["lat"], position["lon"])

    return sorted(fitting, key=lambda v: (away(v), *ties(v)))


class Assigner:
    """Takes drones for one mission through the fleet bridge."""

    def __init__(self, fleet: FleetClient, mission_id: str, min_battery: float, now_ms: Callable[[], int]):
        self._fleet = fleet
        self._mission_id = mission_id
        self._min_battery = min_battery
        self._now_ms = now_ms

    def acquire(self, requirements: list[Requirement], exclude: Iterable[str] = ()) -> list[str]:
        """One drone id per requirement, in the requirements' order, all assigned to the mission;
        raises ``requirements`` (nothing kept) when one cannot be met.

        Every mission's acquisition holds one Redis lock (:data:`ASSIGN_LOCK`): without it two
        missions each wanting two of the last two drones could take one each and both fail; with
        it the first gets both and the second finds none. The bridge still has the last word on
        each drone (one that timed out meanwhile is refused and the next candidate tried)."""
        lock = self._fleet.redis.lock(ASSIGN_LOCK, timeout=LOCK_TTL_S, blocking_timeout=LOCK_WAIT_S)
        try:
            if not lock.acquire():
                raise MissionAbort(
                    Cause.REQUIREMENTS,
                    f"no turn to assign drones within {LOCK_WAIT_S:g} s (other missions held it)",
                )
        except RedisError as exc:
            raise MissionAbort(Cause.REQUIREMENTS, f"cannot take the assignment lock: {exc}") from None
        try:
            return self._acquire(requirements, exclude)
        finally:
            with contextlib.suppress(LockError, RedisError):  # expired: nothing left to release
                lock.release()

    def _acquire(self, requirements: list[Requirement], exclude: Iterable[str]) -> list[str]:
        taken: dict[int, str] = {}
        try:
            views = self._fleet.drones()
            for index in priority_order(requirements):
                busy = set(exclude) | set(taken.values())
                taken[index] = self._take(
                    requirements[index], [v for v in views if v.drone.drone_id not in busy]
                )
        except BaseException:
            self.release(list(taken.values()))
            raise
        return [taken[i] for i in range(len(requirements))]

    def _take(self, requirement: Requirement, views: list[DroneView]) -> str:
        reasons: list[str] = []
        timeout_ms = self._fleet.settings.drone_timeout_ms
        candidates = rank(requirement, views)
        if requirement.kind == "id" and not candidates:
            reasons.append(f"{requirement.drone_id}: not known to the ground station")
        for view in candidates:
            drone_id = view.drone.drone_id
            why = preflight(
                view,
                mission_id=self._mission_id,
                min_battery=self._min_battery,
                now_ms=self._now_ms(),
                timeout_ms=timeout_ms,
            )
            if why is None:
                try:
                    self._fleet.assign_mission(drone_id, self._mission_id)
                    return drone_id
                except BridgeTimeout:
                    # The bridge may yet have assigned it: give it back, and say so.
                    self.release([drone_id])
                    why = "the fleet bridge did not answer the assignment"
                except fleet_errors.DroneConflict as exc:
                    why = exc.detail
                except fleet_errors.DroneNotFound:
                    why = "not known to the ground station"
                except FLEET_ERRORS as exc:
                    why = f"{type(exc).__name__}: {exc}"
            reasons.append(f"{drone_id}: {why}")
        listed = "; ".join(reasons[:MAX_REASONS]) + (" …" if len(reasons) > MAX_REASONS else "")
        raise MissionAbort(
            Cause.REQUIREMENTS,
            f"no drone for {requirement}" + (f" ({listed})" if listed else " (no drone fits)"),
        )

    def release(self, drone_ids: list[str]) -> list[str]:
        """Give drones back; returns the errors (a drone the bridge already let go is not one)."""
        problems = []
        for drone_id in drone_ids:
            try:
                self._fleet.release_mission(drone_id, self._mission_id)
            except fleet_errors.DroneNotInMission:
                pass
            except FLEET_ERRORS as exc:
                problems.append(f"{drone_id}: {exc}")
        return problems
