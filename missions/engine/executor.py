"""Sending a mission's commands and waiting for them, with pause and resume.

Every command of a mission — its code's, its plugins', a replacement's — goes through
:meth:`CommandExecutor.run`: it waits while the mission is paused, sends through the fleet client as
the mission (the ground admits it only for a drone the mission holds), waits for the command's first
or terminal status, and turns a failure into ``cmd_exec`` with the drone's reason.

Pausing cancels the commands in flight (the drones hold where they are) and remembers how to carry
each on: a ``move`` resumes as a flight to its target (the start status told where that is), a turn
as the turn left to its heading, the others as they were sent. On resume they are sent again and the
mission's code, which waited all along, goes on as if nothing happened.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from agent.geo import angle_difference_deg, normalize_deg
from fleet.client import FleetClient
from fleet.domain.descriptions import describe_command
from fleet.domain.events import CommandSource
from missions.engine.causes import Cause
from missions.engine.errors import FLEET_ERRORS, MissionAbort, from_fleet_error

log = logging.getLogger("missions.engine")

#: Commands over in an instant: nothing to carry on after a pause.
INSTANT = frozenset({"arm", "disarm", "cancel", "start_offboard", "stop_offboard"})
#: Longest wait for the telemetry that follows a command's end (agents send several a second).
SETTLE_S = 2.0
#: How long a command may take to report that it started (or, for instant ones, ended).
START_TIMEOUT_S = 20.0
#: What a mission may wait for: the first status of a command, or its last.
_UNTIL: dict[str, Literal["start", "end"]] = {"start": "start", "end": "end"}


class Stopped(Exception):
    """The request was cancelled or the mission is ending: nobody waits for the answer."""


@dataclass
class Ticket:
    """One request of the mission: cancelled when its subroutine is stopped or the mission ends."""

    cancelled: threading.Event = field(default_factory=threading.Event)
    #: The command it waits on now, for a cancel to reach the drone.
    flight: _Flight | None = None


@dataclass(eq=False)  # identity: a flight is kept in a set while it waits
class _Flight:
    drone_id: str
    body: dict[str, Any]
    turn_goal: float | None = None
    interrupted: bool = False
    resume: Callable[[], dict[str, Any] | None] | None = None


class Pause:
    """The mission's pause switch; closing it (the mission ends) releases everyone waiting."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._paused = False
        self._closed = False

    def set(self, paused: bool) -> bool:
        """Returns whether it changed."""
        with self._cond:
            changed, self._paused = self._paused != paused, paused
            self._cond.notify_all()
        return changed

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def wait_running(self, ticket: Ticket) -> None:
        with self._cond:
            while self._paused and not self._closed and not ticket.cancelled.is_set():
                self._cond.wait(0.1)
        if self._closed or ticket.cancelled.is_set():
            raise Stopped


class CommandExecutor:
    def __init__(self, fleet: FleetClient, mission_id: str, command_timeout_s: float, pause: Pause):
        self._fleet = fleet
        self.source = CommandSource.mission(mission_id)
        self._timeout_s = command_timeout_s
        self.pause = pause
        self._lock = threading.Lock()
        self._flights: set[_Flight] = set()

    def run(self, drone_id: str, body: dict[str, Any], until: str, ticket: Ticket) -> str:
        """Send ``body`` to ``drone_id`` and return the state of the awaited status (``start``,
        ``finish``, ``success``, or ``cancel``/``stop`` when another command replaced it)."""
        wait = _UNTIL.get(until)
        if wait is None:
            raise MissionAbort(Cause.SECURITY, f"the sandbox asked to wait until {str(until)[:40]!r}")
        while True:
            self.pause.wait_running(ticket)
            flight = _Flight(drone_id, body)
            if body.get("cmd") == "turn":
                flight.turn_goal = self._turn_goal(drone_id, body)
            status = self._send(flight, wait, ticket)
            state = status["state"]
            if state == "failure":
                reason = status.get("reason") or "no reason given"
                raise MissionAbort(Cause.CMD_EXEC, f"{drone_id} could not {self._what(body)}: {reason}")
            if state in ("cancel", "stop") and flight.interrupted and not ticket.cancelled.is_set():
                resumed = flight.resume() if flight.resume else None
                if resumed is not None:
                    body = resumed
                    continue
            if until == "end":
                self._settle(drone_id)
            return state

    def _settle(self, drone_id: str) -> None:
        """Wait for the drone's next telemetry: what the mission reads after a command then shows
        the command done (armed after ``arm``, at the target after ``move``), not the state of a
        message sent before it ended."""
        try:
            self._fleet.next_telemetry(drone_id, SETTLE_S)
        except FLEET_ERRORS as exc:
            log.warning("no telemetry from %s after a command: %s", drone_id, exc)

    def _send(self, flight: _Flight, until: Literal["start", "end"], ticket: Ticket) -> dict[str, Any]:
        cmd = flight.body.get("cmd")
        timeout = START_TIMEOUT_S if until == "start" or cmd in INSTANT else self._timeout_s
        with self._lock:
            self._flights.add(flight)
        ticket.flight = flight
        try:
            _, status = self._fleet.send_and_wait(
                flight.drone_id, flight.body, self.source, until, timeout, require_bridge=True
            )
        except FLEET_ERRORS as exc:
            raise from_fleet_error(exc, f"{self._what(flight.body)} {flight.drone_id}") from None
        finally:
            ticket.flight = None
            with self._lock:
                self._flights.discard(flight)
        if status is None:
            if ticket.cancelled.is_set():
                raise Stopped
            raise MissionAbort(
                Cause.CMD_EXEC,
                f"{flight.drone_id} did not complete '{self._what(flight.body)}' within {timeout:g} s",
            )
        return status

    @staticmethod
    def _what(body: dict[str, Any]) -> str:
        cmd = body.get("cmd")
        params = {k: v for k, v in body.items() if k not in ("mode", "cmd", "cmdId")}
        try:
            return describe_command(str(cmd), params).lower()
        except (KeyError, TypeError, ValueError):
            return str(cmd)

    def _heading(self, drone_id: str) -> float | None:
        try:
            view = self._fleet.drone(drone_id)
        except FLEET_ERRORS:
            return None
        heading = (view.telemetry or {}).get("heading") if view else None
        return heading if isinstance(heading, int | float) else None

    def _turn_goal(self, drone_id: str, body: dict[str, Any]) -> float | None:
        heading = self._heading(drone_id)
        return None if heading is None else normalize_deg(heading + float(body.get("deg", 0)))

    def cancel(self, ticket: Ticket) -> None:
        """The request's caller is gone: stop its command on the drone (the drone holds)."""
        ticket.cancelled.set()
        flight = ticket.flight
        if flight is not None and flight.body.get("cmd") not in INSTANT:
            self._hold(flight.drone_id)

    def interrupt_all(self) -> list[str]:
        """Pause: cancel every command in flight, remembering how to carry it on; returns the
        drones told to hold."""
        with self._lock:
            flights = [f for f in self._flights if f.body.get("cmd") not in INSTANT]
        held = []
        for flight in flights:
            flight.resume = self._resumer(flight)
            flight.interrupted = True
            self._hold(flight.drone_id)
            held.append(flight.drone_id)
        return held

    def _resumer(self, flight: _Flight) -> Callable[[], dict[str, Any] | None]:
        body, cmd = flight.body, flight.body.get("cmd")
        if cmd == "move":
            target = self._current_target(flight.drone_id)

            def to_target() -> dict[str, Any] | None:
                if target is None:
                    return None
                extra = {"speed": body["speed"]} if "speed" in body else {}
                return {"mode": "action", "cmd": "goto", **target, **extra}

            return to_target
        if cmd == "turn":
            goal = flight.turn_goal

            def rest_of_turn() -> dict[str, Any] | None:
                heading = self._heading(flight.drone_id)
                if goal is None or heading is None:
                    return None
                return {**body, "deg": angle_difference_deg(heading, goal)}

            return rest_of_turn
        return lambda: body

    def _current_target(self, drone_id: str) -> dict[str, float] | None:
        """Where the drone's current move goes (the start status's coordinates)."""
        try:
            view = self._fleet.drone(drone_id)
        except FLEET_ERRORS:
            return None
        command = view.drone.current_command if view else None
        params = command.params if command else {}
        if all(isinstance(params.get(k), int | float) for k in ("lat", "lon", "alt")):
            return {k: params[k] for k in ("lat", "lon", "alt")}
        return None

    def _hold(self, drone_id: str) -> None:
        try:
            self._fleet.send_command(
                drone_id, {"mode": "custom", "cmd": "cancel"}, self.source, require_bridge=True
            )
        except FLEET_ERRORS as exc:  # the command it should stop still ends or fails by itself
            log.warning("could not tell %s to hold: %s", drone_id, exc)
