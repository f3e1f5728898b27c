"""Autopilot personalities: how PX4 and ArduPilot Copter answer the same MAVLink."""

from __future__ import annotations

from agent.sim.personalities.ardupilot import ArduPilot
from agent.sim.personalities.base import Personality
from agent.sim.personalities.px4 import Px4
from agent.sim.vehicle import Vehicle

PERSONALITIES: dict[str, type[Personality]] = {"px4": Px4, "ardupilot": ArduPilot}


def create(vehicle: Vehicle) -> Personality:
    return PERSONALITIES[vehicle.cfg.autopilot](vehicle, vehicle.cfg.params)
