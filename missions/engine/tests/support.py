"""What the engine's tests share: an in-memory recorder (the test's collaborator in place of the
application's database), mission specs, runs in the background, and the bridge's mission-end
requests delivered to running missions as the application does (a follower of each mission's end
stream, ``missions/engine/fleet_end.py``, feeding its control)."""

from __future__ import annotations

import textwrap
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pytest

from fleet.client import FleetClient
from missions.engine.api import Limits, MissionControl, MissionSpec, MissionStatus, Outcome, run_mission
from missions.engine.fleet_end import follow_end_requests
from plugins.registry import PluginRegistry
from tests.ros_probe import wait_until

#: Limits for tests: short enough that a runaway test mission ends in seconds.
TEST_LIMITS = {"cpu_s": 20.0, "wall_s": 240.0, "command_timeout_s": 120.0}


@dataclass
class MemoryRecorder:
    """Everything the engine records about a run, in order; thread-safe."""

    statuses: list[dict[str, Any]] = field(default_factory=list)
    logs: list[dict[str, Any]] = field(default_factory=list)
    traces: list[dict[str, Any]] = field(default_factory=list)
    drone_updates: list[dict[str, list[str]]] = field(default_factory=list)
    plugin_updates: list[list[dict[str, Any]]] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def status(self, status: MissionStatus, **kwargs: Any) -> None:
        with self._lock:
            self.statuses.append({"status": status, **kwargs})

    def log(self, text: str, *, at_ms: int, subroutine: str) -> None:
        with self._lock:
            self.logs.append({"text": text, "at_ms": at_ms, "subroutine": subroutine})

    def trace(self, *, at_ms: int, line: int, subroutine: str, block_id: str | None) -> None:
        with self._lock:
            self.traces.append({"at_ms": at_ms, "line": line, "subroutine": subroutine, "block_id": block_id})

    def drones(self, *, active: list[str], used: list[str]) -> None:
        with self._lock:
            self.drone_updates.append({"active": list(active), "used": list(used)})

    def plugins(self, plugins: list[dict[str, Any]]) -> None:
        with self._lock:
            self.plugin_updates.append(list(plugins))

    def texts(self, subroutine: str | None = None) -> list[str]:
        with self._lock:
            return [e["text"] for e in self.logs if subroutine is None or e["subroutine"] == subroutine]

    def lines(self, subroutine: str = "main") -> list[int]:
        with self._lock:
            return [t["line"] for t in self.traces if t["subroutine"] == subroutine]


def mission_spec(source: str, **kwargs: Any) -> MissionSpec:
    limits = {**TEST_LIMITS, **kwargs.pop("limits", {})}
    return MissionSpec(
        mission_id=kwargs.pop("mission_id", f"t-{uuid.uuid4().hex[:10]}"),
        name=kwargs.pop("name", "test mission"),
        source=textwrap.dedent(source).strip() + "\n",
        limits=Limits(**limits),
        **kwargs,
    )


class Run:
    """A mission running on a thread: its recorder and control, and its outcome once over."""

    def __init__(
        self,
        source: str,
        fleet: FleetClient,
        *,
        plugins: PluginRegistry | None = None,
        control: MissionControl | None = None,
        **spec: Any,
    ):
        self.spec = mission_spec(source, **spec)
        self.recorder = MemoryRecorder()
        self.control = control or MissionControl()
        self.outcome: Outcome | None = None
        self._thread = threading.Thread(
            target=self._run, args=(fleet, plugins or PluginRegistry()), name=f"run-{self.spec.mission_id}"
        )
        self._thread.start()

    def _run(self, fleet: FleetClient, plugins: PluginRegistry) -> None:
        self.outcome = run_mission(self.spec, fleet, self.recorder, self.control, plugins=plugins)

    def wait(self, timeout_s: float = 120) -> Outcome:
        self._thread.join(timeout_s)
        assert self.outcome is not None, f"mission {self.spec.mission_id} still running after {timeout_s} s"
        return self.outcome

    def wait_log(self, predicate: Callable[[str], bool], what: str, timeout_s: float = 60) -> str:
        def found() -> str | None:
            if self.outcome is not None:
                raise AssertionError(
                    f"the mission ended ({self.outcome}) before {what}: {self.recorder.texts()}"
                )
            return next((t for t in self.recorder.texts() if predicate(t)), None)

        return wait_until(found, timeout_s, what)


def run(
    source: str, fleet: FleetClient, timeout_s: float = 120, **kwargs: Any
) -> tuple[Outcome, MemoryRecorder]:
    """Run a mission to its end."""
    mission = Run(source, fleet, **kwargs)
    return mission.wait(timeout_s), mission.recorder


class EndRequests:
    """The application's part in the fleet's requests to end missions, for tests: a follower of
    each attached mission's end stream (``follow_end_requests``) on a thread of its own."""

    def __init__(self, fleet: FleetClient):
        self._fleet = fleet
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def attach(self, mission_id: str, control: MissionControl) -> MissionControl:
        thread = threading.Thread(
            target=follow_end_requests,
            args=(self._fleet, mission_id, control, self._stop),
            name=f"end-requests-{mission_id}",
            daemon=True,
        )
        thread.start()
        self._threads.append(thread)
        return control

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(5)
            assert not thread.is_alive(), f"{thread.name} did not return once stopped"


#: Redis database for missions that use no drone (no bridge writes there).
BARE_DB = 12


@pytest.fixture(scope="module")
def bare_fleet(redis_url: str) -> FleetClient:
    """A fleet client on a real Redis where no bridge runs: for missions that use no drone."""
    return FleetClient(redis_url.rsplit("/", 1)[0] + f"/{BARE_DB}")


def wait_for(predicate: Callable[[], Any], what: str, timeout_s: float = 30) -> Any:
    return wait_until(predicate, timeout_s, what)


def elapsed(start: float) -> float:
    return time.monotonic() - start
