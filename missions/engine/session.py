"""One mission run's state on the supervisor's side, and the operations its code and plugins use.

A :class:`Session` holds the mission's drones (:class:`Holdings`), its pause switch, its command
executor, its plugins, and its verdict: the first cause that ends the run wins, whoever finds it
(the sandbox, a command, a plugin, the fleet, the user). Every operation takes a drone by handle, so
nothing here can reach a drone the mission does not hold.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from fleet.client import FleetClient
from fleet.domain.drone import DroneState
from missions.engine.api import Cause, MissionSpec, Outcome, Recorder
from missions.engine.assignment import Assigner, Requirement
from missions.engine.errors import FLEET_ERRORS, MissionAbort, from_fleet_error
from missions.engine.executor import CommandExecutor, Pause, Stopped, Ticket
from missions.engine.holdings import Holdings, Slot
from missions.engine.plugin_host import PluginHost
from plugins.registry import PluginRegistry

log = logging.getLogger("missions.engine")

#: Below this height above home a replacement climbs to the default takeoff altitude instead.
MIN_REPLACEMENT_HEIGHT_M = 2.0


def now_ms() -> int:
    return time.time_ns() // 1_000_000


class SafeRecorder:
    """The application's recorder, one call at a time, never raising into the engine (a failure is
    logged with its traceback and counted in ``failures``)."""

    def __init__(self, recorder: Recorder):
        self._recorder = recorder
        self._lock = threading.Lock()
        self.failures = 0

    def _call(self, name: str, *args: Any, **kwargs: Any) -> None:
        with self._lock:
            try:
                getattr(self._recorder, name)(*args, **kwargs)
            except Exception:
                self.failures += 1
                log.exception("mission recorder failed in %s", name)

    def status(self, *args: Any, **kwargs: Any) -> None:
        self._call("status", *args, **kwargs)

    def log(self, *args: Any, **kwargs: Any) -> None:
        self._call("log", *args, **kwargs)

    def trace(self, **kwargs: Any) -> None:
        self._call("trace", **kwargs)

    def drones(self, active: list[str], used: list[str]) -> None:
        self._call("drones", active=active, used=used)

    def plugins(self, plugins: list[dict[str, Any]]) -> None:
        self._call("plugins", plugins)


class Session:
    def __init__(
        self,
        spec: MissionSpec,
        fleet: FleetClient,
        recorder: SafeRecorder,
        registry: PluginRegistry,
        on_verdict: Callable[[], None] = lambda: None,
    ):
        self.spec = spec
        #: Called once the run has its verdict (the supervisor's loop wakes up to end it).
        self._on_verdict = on_verdict
        self.fleet = fleet
        self.recorder = recorder
        self.ending = threading.Event()
        self._verdict: Outcome | None = None
        self._lock = threading.Lock()
        self.holdings = Holdings(self._drones_changed)
        self.pause = Pause()
        self.executor = CommandExecutor(fleet, spec.mission_id, spec.limits.command_timeout_s, self.pause)
        self.assigner = Assigner(fleet, spec.mission_id, spec.limits.min_battery, now_ms)
        self.plugins = PluginHost(self, registry)
        self._assign_lock = threading.Lock()

    # -- verdict -------------------------------------------------------------------------------
    def conclude(self, cause: Cause, detail: str | None, line: int | None) -> bool:
        """Record why the run ends; only the first call counts. Returns whether this one did."""
        with self._lock:
            if self._verdict is not None:
                return False
            self._verdict = Outcome(cause.status, cause, detail, line)
        self.ending.set()
        self.pause.close()
        self._on_verdict()
        return True

    @property
    def verdict(self) -> Outcome | None:
        return self._verdict

    def log(self, text: str, subroutine: str = "engine") -> None:
        self.recorder.log(text, at_ms=now_ms(), subroutine=subroutine)

    def _drones_changed(self, active: list[str], used: list[str]) -> None:
        self.recorder.drones(active, used)

    # -- drones --------------------------------------------------------------------------------
    def assign(self, requirements: list[Requirement]) -> list[Slot]:
        """Take one drone per requirement (atomic for this call; ``requirements`` if impossible)."""
        if self.ending.is_set():
            raise Stopped
        with self._assign_lock:  # two subroutines assigning at once must not both pick one drone
            ids = self.assigner.acquire(requirements, exclude=self.holdings.active())
            slots = [self.holdings.add(i, r.kind, r.sensors) for i, r in zip(ids, requirements, strict=True)]
        for slot, requirement in zip(slots, requirements, strict=True):
            self.log(f"assigned {slot.drone_id} as {requirement}")
        self.plugins.drones_changed()
        return slots

    def revoke(self, handle: int) -> None:
        drone_id = self.holdings.resolve(handle)
        problems = self.assigner.release([drone_id])
        self.holdings.revoke(handle)
        self.log(f"revoked {drone_id}" + (f" ({'; '.join(problems)})" if problems else ""))

    def replace(self, handle: int, ticket: Ticket) -> str:
        """Put the closest free drone where the handle's drone is; the old one flies home and
        leaves the mission. ``irreplaceable`` for a drone the mission asked for by id or sensors."""
        if self.ending.is_set():
            raise Stopped
        slot = self.holdings.slot(handle)
        old_id = slot.drone_id
        if not slot.replaceable:
            how = "by id" if slot.kind == "id" else "for its sensors"
            raise MissionAbort(
                Cause.IRREPLACEABLE, f"{old_id} was assigned {how}: no other drone can replace it"
            )
        telemetry = self._view(old_id).telemetry or {}
        position, home = telemetry.get("position"), telemetry.get("home")
        if not position:
            raise MissionAbort(Cause.IRREPLACEABLE, f"{old_id} has reported no position to be replaced at")
        with self._assign_lock:
            new_id = self.assigner.acquire(
                [Requirement("near", lat=position["lat"], lon=position["lon"])],
                exclude=self.holdings.active(),
            )[0]
            self.holdings.swap(handle, new_id)
        self.log(f"replacing {old_id} with {new_id}")
        self.plugins.drones_changed()
        try:
            height = position.get("relative_alt") or 0.0
            takeoff: dict[str, Any] = {"mode": "action", "cmd": "takeoff"}
            if height >= MIN_REPLACEMENT_HEIGHT_M:
                takeoff["alt"] = min(height, 1000.0)
            goto = {"mode": "action", "cmd": "goto", "lat": position["lat"], "lon": position["lon"]}
            if isinstance(position.get("alt"), int | float) and height >= MIN_REPLACEMENT_HEIGHT_M:
                goto["alt"] = position["alt"]
            if isinstance(telemetry.get("heading"), int | float):
                goto["yaw"] = telemetry["heading"] % 360
            for body in ({"mode": "action", "cmd": "arm"}, takeoff, goto):
                self.executor.run(new_id, body, "end", ticket)
        finally:
            self._send_home(old_id, home is not None)
        return new_id

    def _send_home(self, drone_id: str, has_home: bool) -> None:
        try:
            if has_home:
                self.fleet.send_command(
                    drone_id, {"mode": "action", "cmd": "return"}, self.executor.source, require_bridge=True
                )
        except FLEET_ERRORS as exc:
            self.log(f"could not send {drone_id} home: {exc}")
        problems = self.assigner.release([drone_id])
        self.log(f"{drone_id} sent home and released" + (f" ({'; '.join(problems)})" if problems else ""))

    def _view(self, drone_id: str) -> Any:
        try:
            view = self.fleet.drone(drone_id)
        except FLEET_ERRORS as exc:
            raise from_fleet_error(exc, f"read {drone_id}") from None
        if view is None:
            raise MissionAbort(Cause.TIMEOUT, f"{drone_id} is no longer known to the ground station")
        return view

    def command(self, handle: int, body: Any, until: Any, ticket: Ticket) -> str:
        if not isinstance(body, dict):
            raise MissionAbort(Cause.SECURITY, "the sandbox sent a command that is not an object")
        return self.executor.run(self.holdings.resolve(handle), body, until, ticket)

    def snapshot(self, handle: int) -> dict[str, Any]:
        """The drone as the mission's wrapper shows it (see ``missions.dsl.drone``)."""
        view = self._view(self.holdings.resolve(handle))
        drone, telemetry = view.drone, view.telemetry or {}
        command = drone.current_command
        battery = (telemetry.get("battery") or {}).get("remaining_percent")
        return {
            "id": drone.drone_id,
            "state": str(drone.state),
            "armed": bool(telemetry.get("armed")),
            "cmd": None
            if command is None
            else {"name": command.cmd, "description": command.description, "params": command.params},
            "position": telemetry.get("position"),
            "home": telemetry.get("home"),
            "battery": battery,
            "heading": telemetry.get("heading"),
            "speed": telemetry.get("speed"),
            "sensors": {t: r.value for t, r in drone.sensors.items()},
            "timed_out": drone.timed_out or drone.state is DroneState.UNKNOWN,
        }

    def next_telemetry(self, handle: int, ticket: Ticket) -> None:
        """Return with the drone's next telemetry message (``timeout`` if it stays silent)."""
        drone_id = self.holdings.resolve(handle)
        limit_s = 3 * self.fleet.settings.drone_timeout_ms / 1000
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline:
            if ticket.cancelled.is_set() or self.ending.is_set():
                raise Stopped
            try:
                if self.fleet.next_telemetry(drone_id, min(1.0, max(0.01, deadline - time.monotonic()))):
                    return
            except FLEET_ERRORS as exc:
                raise from_fleet_error(exc, f"wait for {drone_id}") from None
        raise MissionAbort(Cause.TIMEOUT, f"no telemetry from {drone_id} for {limit_s:g} s")
