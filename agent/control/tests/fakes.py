"""A scriptable in-memory FlightController for the pure command-core tests.

It is the one place a fake is allowed (the core is pure logic): each method records the call and
moves the snapshot the way an autopilot's mode would change; tests move the vehicle themselves
(``climb``, ``fly_to``) to play out the manoeuvre, so completion rules are exercised exactly.
"""

from __future__ import annotations

import json
from dataclasses import replace
from typing import Any

from agent import geo
from agent.config import validate_config
from agent.control.core import CommandCore
from agent.mavlink.driver import (
    CommandRejected,
    FlightController,
    GlobalTarget,
    NotConnected,
    Setpoint,
    StateListener,
    TextListener,
)
from agent.mavlink.vehicle import GlobalPosition, VehicleState
from agent.protocol import now_ms, validate

HOME = GlobalPosition(40.633490, -8.660815, 8.2)


class FakeFlightController(FlightController):
    def __init__(self) -> None:
        self._state = VehicleState(
            connected=True,
            autopilot="px4",
            flight_mode="ready",
            landed_state="on_ground",
            position=HOME,
            home=HOME,
            gps_fix="fix_3d",
            satellites=12,
            ready_to_arm=True,
        )
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        #: method name → reason: the next calls of it raise CommandRejected.
        self.reject: dict[str, str] = {}

    # -- test controls
    def set(self, **changes: Any) -> None:
        self._state = replace(self._state, **changes)

    def climb(self, relative_alt_m: float) -> None:
        pos = self._state.position or HOME
        assert self._state.home is not None
        self.set(
            relative_alt_m=relative_alt_m,
            position=GlobalPosition(pos.lat_deg, pos.lon_deg, self._state.home.alt_amsl_m + relative_alt_m),
            landed_state="in_air",
        )

    def fly_to(self, position: GlobalPosition) -> None:
        assert self._state.home is not None
        self.set(position=position, relative_alt_m=position.alt_amsl_m - self._state.home.alt_amsl_m)

    def touch_down(self, disarm: bool = True) -> None:
        self.climb(0.0)
        self.set(landed_state="on_ground", armed=not disarm)

    def names(self) -> list[str]:
        return [name for name, _ in self.calls]

    def _do(self, name: str, *args: Any) -> None:
        self.calls.append((name, args))
        if not self._state.connected:
            raise NotConnected(name)
        if name in self.reject:
            raise CommandRejected(name, self.reject[name])

    # -- FlightController
    def start(self) -> None: ...

    def wait_connected(self, timeout_s: float) -> bool:
        return self._state.connected

    def close(self) -> None: ...

    def state(self) -> VehicleState:
        return self._state

    def add_listener(self, on_state: StateListener, on_text: TextListener | None = None) -> None: ...

    def arm(self) -> None:
        self._do("arm")
        self.set(armed=True, manual=False, flight_mode="hold")

    def disarm(self) -> None:
        self._do("disarm")
        self.set(armed=False)

    def takeoff(self, relative_alt_m: float) -> None:
        self._do("takeoff", relative_alt_m)
        self.set(flight_mode="takeoff", landed_state="taking_off", manual=False)

    def land(self) -> None:
        self._do("land")
        self.set(flight_mode="land", landed_state="landing", manual=False)

    def return_to_launch(self, min_relative_alt_m: float) -> None:
        self._do("return_to_launch", min_relative_alt_m)
        self.set(flight_mode="return_to_launch", manual=False)

    def goto(self, target: GlobalTarget) -> None:
        self._do("goto", target)
        self.set(flight_mode="hold", manual=False)

    def hold(self) -> None:
        self._do("hold")
        self.set(flight_mode="hold", manual=False)

    def set_heading(self, heading_deg: float, clockwise: bool | None = None) -> None:
        self._do("set_heading", heading_deg, clockwise)

    def start_offboard(self, setpoint: Setpoint | None = None) -> None:
        self._do("start_offboard", setpoint)
        self.set(flight_mode="offboard", manual=False)

    def set_setpoint(self, setpoint: Setpoint) -> None:
        self._do("set_setpoint", setpoint)

    def stop_offboard(self) -> None:
        self._do("stop_offboard")
        self.set(flight_mode="hold")


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class Rig:
    """A core wired to the fake FC, a fake clock and a list of published statuses (each one
    validated against the wire schema, so a malformed status fails the test that caused it)."""

    def __init__(self, **config: Any) -> None:
        self.config = validate_config({"takeoffAltitude": 3.0, "linkLossTimeoutS": 15, **config})
        self.fc = FakeFlightController()
        self.clock = FakeClock()
        self.published: list[dict[str, Any]] = []
        self.history: list[dict[str, Any]] = []
        self.core = CommandCore("drone01", self.config, self.fc, self._publish, self.clock)
        self.core.tick()

    def _publish(self, message: dict[str, Any]) -> None:
        validate("status", message)
        self.published.append(message)

    def send(self, cmd: str, drone: str = "drone01", **params: Any) -> None:
        mode = {"cancel": "custom", "turn": "custom", "move": "custom"}.get(cmd)
        if mode is None:
            mode = (
                "offboard"
                if "offboard" in cmd or "_ned" in cmd or "attitude" in cmd or "body" in cmd
                else "action"
            )
        message = {"droneId": drone, "timestamp": now_ms(), "mode": mode, "cmd": cmd, **params}
        self.core.handle_raw_command(json.dumps(message))

    def tick(self, seconds: float = 0.05) -> None:
        self.clock.now += seconds
        self.core.tick()

    def states(self) -> list[tuple[str, str]]:
        """(command or component, state) of every status so far, connect excluded."""
        return [
            (m.get("command") or m["component"], m["state"])
            for m in self.published
            if m.get("state") != "connect"
        ]

    def take(self) -> list[tuple[str, str]]:
        """The statuses since the last take()."""
        result = self.states()
        self.history.extend(self.published)
        self.published.clear()
        return result

    def last(self) -> dict[str, Any]:
        """The latest status, taken or not."""
        return (self.history + self.published)[-1]

    def flying(self, relative_alt_m: float = 3.0, heading_deg: float = 0.0) -> None:
        """Armed and hovering at ``relative_alt_m``, facing ``heading_deg``, after a finished takeoff."""
        self.fc.set(heading_deg=heading_deg)
        self.send("arm")
        self.send("takeoff", alt=relative_alt_m)
        self.fc.climb(relative_alt_m)
        self.fc.set(flight_mode="hold")
        self.tick()
        self.take()

    def offset(self, north_m: float, east_m: float, up_m: float = 0.0) -> GlobalPosition:
        pos = self.fc.state().position
        assert pos is not None
        return geo.offset_ned(pos, north_m, east_m, -up_m)
