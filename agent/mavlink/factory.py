"""``open_flight_controller(url)``: one FlightController whatever autopilot answers.

Which driver fits is only known from the first HEARTBEAT, but the core wants an object before
that (to start it and wait with its own timeout). So the factory returns a thin front that owns
the link, builds the PX4 or ArduPilot driver on the reader thread the moment the autopilot
identifies itself, and delegates to it from then on.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from agent.mavlink.ardupilot import ArduPilotDriver
from agent.mavlink.base import MavlinkDriver
from agent.mavlink.connection import parse_url
from agent.mavlink.driver import (
    FlightController,
    GlobalTarget,
    NotConnected,
    Setpoint,
    StateListener,
    TextListener,
)
from agent.mavlink.link import MavLink
from agent.mavlink.px4 import Px4Driver
from agent.mavlink.vehicle import Autopilot, VehicleState

_LINK_OPTIONS = ("system_id", "component_id", "heartbeat_timeout_s", "ack_timeout_s", "command_attempts")
_DRIVER_OPTIONS = ("stream_rate_hz", "setpoint_rate_hz")
_DRIVERS: dict[Autopilot, type[MavlinkDriver]] = {"px4": Px4Driver, "ardupilot": ArduPilotDriver}


def open_flight_controller(url: str, **options: Any) -> FlightController:
    """A FlightController for the autopilot at ``url`` (see :func:`~agent.mavlink.connection.parse_url`).

    Options: ``ack_timeout_s`` (1.5; per operation step, split over ``command_attempts`` = 3
    sends), ``heartbeat_timeout_s`` (3.0; ``connected`` turns false after this silence),
    ``stream_rate_hz`` (10; position/attitude telemetry requested from the autopilot),
    ``setpoint_rate_hz`` (offboard stream; 20 for PX4, 10 for ArduPilot), ``system_id`` (245) and
    ``component_id`` (191, MAV_COMP_ID_ONBOARD_COMPUTER). Nothing is opened until ``start()``;
    a bad URL or unknown option raises ValueError at once.
    """
    unknown = sorted(set(options) - set(_LINK_OPTIONS) - set(_DRIVER_OPTIONS))
    if unknown:
        raise ValueError(f"unknown flight-controller option(s): {', '.join(unknown)}")
    link = MavLink(parse_url(url), **{k: v for k, v in options.items() if k in _LINK_OPTIONS})
    return AutoFlightController(link, **{k: v for k, v in options.items() if k in _DRIVER_OPTIONS})


class AutoFlightController(FlightController):
    """Delegates to the driver chosen by the first HEARTBEAT; NotConnected until then."""

    def __init__(self, link: MavLink, **driver_options: Any):
        self.link = link
        self._driver_options = driver_options
        self._driver: MavlinkDriver | None = None
        self._built = threading.Event()
        link.on_identified = self._build

    def _build(self, autopilot: Autopilot) -> None:
        self._driver = _DRIVERS[autopilot](self.link, **self._driver_options)
        self._built.set()

    @property
    def driver(self) -> MavlinkDriver:
        driver = self._driver
        if driver is None:
            raise NotConnected(f"no flight controller has answered on {self.link.address} yet")
        return driver

    def start(self) -> None:
        self.link.start()

    def wait_connected(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        if not self._built.wait(timeout_s):
            return False
        # The driver's own wait covers the stream requests after the first heartbeat.
        return self.driver.wait_connected(max(0.0, deadline - time.monotonic()))

    def close(self) -> None:
        if self._driver is not None:
            self._driver.close()
        else:
            self.link.close()

    def state(self) -> VehicleState:
        return self.link.state()

    def add_listener(self, on_state: StateListener, on_text: TextListener | None = None) -> None:
        self.link.add_listener(on_state, on_text)

    def arm(self) -> None:
        self.driver.arm()

    def disarm(self) -> None:
        self.driver.disarm()

    def takeoff(self, relative_alt_m: float) -> None:
        self.driver.takeoff(relative_alt_m)

    def land(self) -> None:
        self.driver.land()

    def return_to_launch(self, min_relative_alt_m: float) -> None:
        self.driver.return_to_launch(min_relative_alt_m)

    def goto(self, target: GlobalTarget) -> None:
        self.driver.goto(target)

    def hold(self) -> None:
        self.driver.hold()

    def set_heading(self, heading_deg: float, clockwise: bool | None = None) -> None:
        self.driver.set_heading(heading_deg, clockwise)

    def start_offboard(self, setpoint: Setpoint | None = None) -> None:
        self.driver.start_offboard(setpoint)

    def set_setpoint(self, setpoint: Setpoint) -> None:
        self.driver.set_setpoint(setpoint)

    def stop_offboard(self) -> None:
        self.driver.stop_offboard()
