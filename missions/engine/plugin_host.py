"""Running a mission's enabled plugins beside its code, in the supervisor.

``enable(name, **params)`` resolves the plugin in the registry, builds its instance for this mission
and starts it; then, for every drone the mission holds (and each one it gets later), a monitor
thread calls the plugin's ``on_telemetry`` after each telemetry message of that drone, until the
drone is revoked, the plugin disabled or the mission over. An exception escaping a plugin ends the
mission with ``plugin_error``; the plugin reaches drones only through :class:`Context`, which knows
only the mission's drones.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Literal

from missions.engine.causes import Cause
from missions.engine.errors import FLEET_ERRORS, MissionAbort
from missions.engine.executor import Stopped, Ticket
from plugins.registry import MissionPlugin, PluginDisabled, PluginError, PluginRegistry, PluginSpec

if TYPE_CHECKING:
    from missions.engine.session import Session

#: How long a monitor waits for one telemetry message before it checks whether it should stop.
MONITOR_SLICE_S = 1.0


class Context:
    """A plugin's view of its mission (:class:`plugins.registry.PluginContext`)."""

    def __init__(self, session: Session, spec: PluginSpec, ticket: Ticket):
        self._session, self._spec, self._ticket = session, spec, ticket

    @property
    def mission_id(self) -> str:
        return self._session.spec.mission_id

    def _handle(self, drone_id: str) -> int:
        slot = self._session.holdings.holds(drone_id)
        if slot is None:
            raise PermissionError(
                f"plugin {self._spec.id}: mission {self.mission_id} does not hold {drone_id!r}"
            )
        return slot.handle

    def drones(self) -> list[str]:
        return self._session.holdings.active()

    def drone(self, drone_id: str) -> dict[str, Any]:
        return self._session.snapshot(self._handle(drone_id))

    def command(self, drone_id: str, body: dict[str, Any], wait: Literal["start", "end"] = "end") -> str:
        return self._session.command(self._handle(drone_id), body, wait, self._ticket)

    def assign(self, requirement: dict[str, Any]) -> str:
        from missions.engine.assignment import Requirement

        slot = self._session.assign([Requirement.parse(requirement)])[0]
        return slot.drone_id

    def replace(self, drone_id: str) -> str:
        return self._session.replace(self._handle(drone_id), self._ticket)

    def revoke(self, drone_id: str) -> None:
        self._session.revoke(self._handle(drone_id))

    def log(self, text: str) -> None:
        self._session.log(str(text), subroutine=f"plugin:{self._spec.id}")

    def fail(self, cause: str, detail: str) -> None:
        self._session.conclude(Cause(cause), f"plugin {self._spec.id}: {detail}", None)


class _Running:
    def __init__(self, spec: PluginSpec, params: dict[str, Any], instance: MissionPlugin, ctx: Context):
        self.spec, self.params, self.instance, self.ctx = spec, params, instance, ctx
        self.stopped = threading.Event()
        self.monitored: set[str] = set()


class PluginHost:
    def __init__(self, session: Session, registry: PluginRegistry):
        self._session = session
        self._registry = registry
        self._lock = threading.Lock()
        self._running: dict[str, _Running] = {}

    def enable(self, name: str, params: dict[str, Any]) -> dict[str, Any]:
        if self._session.ending.is_set():  # the mission is over: nothing may start beside it now
            raise Stopped
        try:
            spec, resolved = self._registry.resolve(name, params)
        except PluginError as exc:
            raise MissionAbort(Cause(exc.cause), str(exc)) from None
        with self._lock:
            if name in self._running:
                raise MissionAbort(Cause.PLUGIN_PARAM, f"plugin {name!r} is already enabled in this mission")
        ticket = Ticket()
        ctx = Context(self._session, spec, ticket)
        try:
            instance = spec.factory(resolved)
            running = _Running(spec, resolved, instance, ctx)
            instance.start(ctx)
        except (MissionAbort, Stopped):
            raise
        except Exception as exc:  # the plugin's own failure
            raise MissionAbort(
                Cause.PLUGIN_ERROR, f"plugin {name} failed to start: {type(exc).__name__}: {exc}"
            ) from None
        with self._lock:
            self._running[name] = running
        self._publish()
        self.drones_changed()
        return {"id": spec.id, "version": spec.version, "params": resolved}

    def disable(self, name: str) -> None:
        with self._lock:
            running = self._running.pop(name, None)
        if running is None:
            raise MissionAbort(
                Cause.PLUGIN_DISABLED, str(PluginDisabled(f"plugin {name!r} is not enabled in this mission"))
            )
        self._stop(running)
        self._publish()

    def drones_changed(self) -> None:
        """Start a monitor for every held drone a running plugin does not watch yet."""
        active = self._session.holdings.active()
        with self._lock:
            pending = [(r, d) for r in self._running.values() for d in active if d not in r.monitored]
            for running, drone_id in pending:
                running.monitored.add(drone_id)
        for running, drone_id in pending:
            threading.Thread(
                target=self._monitor,
                args=(running, drone_id),
                name=f"plugin-{running.spec.id}-{drone_id}",
                daemon=True,
            ).start()

    def _monitor(self, running: _Running, drone_id: str) -> None:
        session = self._session
        try:
            while not running.stopped.is_set() and not session.ending.is_set():
                if session.holdings.holds(drone_id) is None:
                    break
                try:
                    telemetry = session.fleet.next_telemetry(drone_id, MONITOR_SLICE_S)
                except FLEET_ERRORS:
                    continue
                if telemetry is None or running.stopped.is_set() or session.ending.is_set():
                    continue
                running.instance.on_telemetry(running.ctx, drone_id)
        except Stopped:
            pass  # the mission is ending while the plugin worked
        except PermissionError as exc:
            if session.holdings.holds(drone_id) is not None:  # not its drone leaving: the plugin's fault
                session.conclude(Cause.PLUGIN_ERROR, f"plugin {running.spec.id}: {exc}", None)
        except MissionAbort as exc:
            session.conclude(exc.cause, exc.detail, None)
        except Exception as exc:  # the plugin's own failure
            session.conclude(
                Cause.PLUGIN_ERROR,
                f"plugin {running.spec.id} on {drone_id}: {type(exc).__name__}: {exc}",
                None,
            )
        finally:
            with self._lock:
                running.monitored.discard(drone_id)

    def _stop(self, running: _Running) -> None:
        running.stopped.set()
        running.ctx._ticket.cancelled.set()
        try:
            running.instance.stop(running.ctx)
        except Exception as exc:  # a plugin failing to stop must not keep the mission from ending
            self._session.log(f"plugin {running.spec.id} failed to stop: {type(exc).__name__}: {exc}")

    def stop_all(self) -> None:
        with self._lock:
            running, self._running = list(self._running.values()), {}
        for plugin in running:
            self._stop(plugin)
        if running:
            self._publish()

    def _publish(self) -> None:
        with self._lock:
            listed = [
                {"id": r.spec.id, "version": r.spec.version, "params": dict(r.params)}
                for r in self._running.values()
            ]
        self._session.recorder.plugins(listed)
