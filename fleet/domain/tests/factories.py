"""Messages and a controllable clock for the domain tests; every message is checked against the
shared schemas, so a test never feeds the updater something a real bridge would have dropped."""

from __future__ import annotations

import copy
from typing import Any, Protocol

from agent.protocol import validate, validate_command
from agent.protocol.schemas import COMMAND_MODES
from fleet.domain.settings import FleetSettings
from fleet.domain.updater import StatusUpdater
from fleet.tests.messages import TELEMETRY

START_MS = 1_611_100_478_263  # 2021-01-19 23:54:38,263 UTC, a fixed start for the clock


class Clock:
    """The injected ``now_ms``: time moves only when a test says so."""

    def __init__(self, start: int = START_MS):
        self.now = start

    def __call__(self) -> int:
        return self.now

    def advance(self, ms: int) -> int:
        self.now += ms
        return self.now


class Stamps(Protocol):
    """What the factories stamp messages with: this module's :class:`Clock`, or the wall clock."""

    @property
    def now(self) -> int: ...


def make_updater(**settings: Any) -> tuple[StatusUpdater, Clock]:
    clock = Clock()
    return StatusUpdater(FleetSettings(**settings), now_ms=clock), clock


def telemetry(clock: Stamps, drone_id: str = "drone01", **overrides: Any) -> dict[str, Any]:
    """Telemetry, landed and healthy, stamped with the clock's time."""
    msg: dict[str, Any] = {**copy.deepcopy(TELEMETRY), "droneId": drone_id, "timestamp": clock.now}
    battery = overrides.pop("battery", None)
    if battery is not None:
        msg["battery"] = {"remaining_percent": battery, "voltage": 12.0}
    msg.update(overrides)
    return validate("telemetry", msg)


def flying(clock: Stamps, drone_id: str = "drone01", **overrides: Any) -> dict[str, Any]:
    """Telemetry of a drone hovering, armed, in air."""
    return telemetry(
        clock, drone_id, **{"armed": True, "landed_state": "in_air", "flight_mode": "hold", **overrides}
    )


def command_status(
    clock: Stamps, command: str, state: str, drone_id: str = "drone01", **extra: Any
) -> dict[str, Any]:
    msg = {"droneId": drone_id, "timestamp": clock.now, "command": command, "state": state, **extra}
    return validate("status", msg)


def system_status(clock: Stamps, state: str, drone_id: str = "drone01", **extra: Any) -> dict[str, Any]:
    msg = {"droneId": drone_id, "timestamp": clock.now, "component": "system", "state": state, **extra}
    return validate("status", msg)


def sensor(clock: Stamps, kind: str = "temperature", value: Any = 51.98, drone_id: str = "drone01") -> dict:
    return validate("sensor", {"droneId": drone_id, "timestamp": clock.now, "type": kind, "value": value})


def command(clock: Stamps, cmd: str, drone_id: str = "drone01", **params: Any) -> dict[str, Any]:
    msg = {"droneId": drone_id, "timestamp": clock.now, "mode": COMMAND_MODES[cmd], "cmd": cmd, **params}
    return validate_command(msg)


def kinds(events: list[Any]) -> list[str]:
    return [type(e).__name__ for e in events]


def lines(events: list[Any]) -> list[str]:
    return [e.text for e in events if type(e).__name__ == "LogLine"]
