"""Stopping from speed on both firmwares: a cancel (hold) during a goto, and stop_offboard.

Measured against the simulator's ground truth: how far the vehicle travels after the stop was asked
for, how much its heading changes, and whether it comes back towards where the stop was asked for
(a stop aimed at a point it cannot brake in time for overshoots and flies back). The simulator runs
at a low speed-up here so that the wall-clock delay between sampling the truth and the stop
command arriving is worth little distance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import pytest

from agent.mavlink.driver import FlightController, GlobalTarget, Setpoint
from agent.mavlink.tests.simulator import (
    Simulator,
    distance_m,
    heading_error,
    offset,
    ready,
    take_off,
    wait_for,
)
from agent.mavlink.vehicle import GlobalPosition

pytestmark = pytest.mark.timeout(180)

SPEEDUP = 2.0
SPEED_MPS = 5.0
#: Distance the truth sample before the stop command may lag it (0.25 s of wall time at 5 m/s, 2x).
LATENCY_M = 2.5
#: Braking distance at 5 m/s of each firmware's stop: PX4's navigator pause, v²/2a at MPC_ACC_HOR
#: 3 m/s² plus its 0.6 s delay phase (7.2 m); ArduPilot's BRAKE at 7.5 m/s² (1.7 m).
BRAKING_M = {"px4": 25 / 6 + 0.6 * 5, "ardupilot": 25 / 15}
TRANSPORT = {"px4": "udp", "ardupilot": "tcp"}


@dataclass
class Stop:
    """What the vehicle did after a stop was asked for, along its direction of travel (east)."""

    travelled_m: float
    farthest_m: float
    heading_change_deg: float
    #: The true state once it stood still.
    end: dict

    @property
    def flew_back_m(self) -> float:
        return self.farthest_m - self.travelled_m


def east_of(sim: Simulator, start: dict) -> float:
    truth = sim.truth()
    return (
        (truth["lon"] - start["lon"]) * math.radians(1) * 6_371_000.0 * math.cos(math.radians(start["lat"]))
    )


def stop_at_speed(sim: Simulator, fc: FlightController, stop: Callable[[], None]) -> Stop:
    """Stop the vehicle (flying east at 5 m/s, facing east) with ``stop`` and watch it settle."""
    wait_for(fc.state, lambda s: s.speed_mps > SPEED_MPS - 0.2, 60, "full speed east")
    wait_for(sim.truth, lambda t: heading_error(t["heading"], 90.0) < 1.0, 30, "facing east")
    at = sim.truth()
    stop()
    farthest = 0.0
    quiet_since = None
    worst_heading = 0.0
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        truth = sim.truth()
        east = east_of(sim, at)
        farthest = max(farthest, east)
        worst_heading = max(worst_heading, heading_error(truth["heading"], at["heading"]))
        if truth["ground_speed"] < 0.05:
            quiet_since = quiet_since or truth["sim_time_s"]
            if truth["sim_time_s"] - quiet_since > 2.0:
                return Stop(east, farthest, worst_heading, truth)
        else:
            quiet_since = None
        time.sleep(0.02)
    raise AssertionError(f"still moving 60 s after the stop: {sim.truth()}")


def airborne(fly, autopilot: str) -> tuple[Simulator, FlightController]:
    sim, fc = fly(autopilot, TRANSPORT[autopilot], speedup=SPEEDUP)
    ready(fc)
    take_off(fc, 10.0)
    return sim, fc


def assert_stopped_safely(autopilot: str, stop: Stop) -> None:
    assert stop.travelled_m <= BRAKING_M[autopilot] + LATENCY_M, stop
    assert stop.flew_back_m < 0.5, stop
    assert stop.heading_change_deg < 3.0, stop


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_cancel_during_a_goto_stops_at_once_keeping_the_heading(fly, autopilot) -> None:
    sim, fc = airborne(fly, autopilot)
    target = offset(fc.state().position, 0.0, 120.0, 0.0)
    fc.goto(
        GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m, yaw_deg=90.0, speed_mps=SPEED_MPS)
    )
    stop = stop_at_speed(sim, fc, fc.hold)
    assert_stopped_safely(autopilot, stop)
    end = GlobalPosition(stop.end["lat"], stop.end["lon"], stop.end["alt_amsl"])
    assert distance_m(end, target) > 60.0, stop  # it did not fly on to the goto target
    assert stop.end["armed"] and fc.state().flight_mode == "hold"


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_stop_offboard_from_a_velocity_stops_at_once_keeping_the_heading(fly, autopilot) -> None:
    sim, fc = airborne(fly, autopilot)
    fc.start_offboard(Setpoint("velocity_ned", east_mps=SPEED_MPS, yaw_deg=90.0))
    stop = stop_at_speed(sim, fc, fc.stop_offboard)
    assert_stopped_safely(autopilot, stop)
    assert fc.state().flight_mode == "hold"
