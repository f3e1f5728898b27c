"""Stopping from speed on both firmwares: a cancel (hold) during a goto, and stop_offboard.

Measured against the simulator's ground truth: how far the vehicle travels from where its firmware
began the stop (the simulator records it, so the wall-clock delay of the command on a busy host
does not count), how much its heading changes, and whether it comes back towards where the stop
was asked for (a stop aimed at a point it cannot brake in time for overshoots and flies back).
"""

from __future__ import annotations

import pytest

from agent.mavlink.driver import FlightController, GlobalTarget, Setpoint
from agent.mavlink.tests.simulator import (
    Simulator,
    Stop,
    distance_m,
    offset,
    ready,
    stop_at_speed,
    take_off,
)
from agent.mavlink.vehicle import GlobalPosition

pytestmark = pytest.mark.timeout(180)

SPEEDUP = 4.0
SPEED_MPS = 5.0
#: How far the braking may exceed its ideal distance: the simulator's steps and the last metres
#: of its position controller settling.
BRAKING_TOLERANCE_M = 0.5
#: Braking distance at 5 m/s of each firmware's stop: PX4's navigator pause, v²/2a at MPC_ACC_HOR
#: 3 m/s² plus its 0.6 s delay phase (7.2 m); ArduPilot's BRAKE at 7.5 m/s² (1.7 m).
BRAKING_M = {"px4": 25 / 6 + 0.6 * 5, "ardupilot": 25 / 15}
TRANSPORT = {"px4": "udp", "ardupilot": "tcp"}


def airborne(fly, autopilot: str) -> tuple[Simulator, FlightController]:
    sim, fc = fly(autopilot, TRANSPORT[autopilot], speedup=SPEEDUP)
    ready(fc)
    take_off(fc, 10.0)
    return sim, fc


def assert_stopped_safely(autopilot: str, stop: Stop) -> None:
    assert stop.braked_m is not None, stop  # the firmware was told to stop and began to
    assert stop.braked_m <= BRAKING_M[autopilot] + BRAKING_TOLERANCE_M, stop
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


def test_without_a_position_estimate_ardupilot_holds_in_guided_keeping_the_heading(fly) -> None:
    sim, fc = airborne(fly, "ardupilot")
    target = offset(fc.state().position, 0.0, 120.0, 0.0)
    fc.goto(
        GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m, yaw_deg=90.0, speed_mps=SPEED_MPS)
    )

    def lose_gps_and_hold() -> None:
        sim.fault(fault="gps_loss", duration_s=600)  # BRAKE needs a position estimate: refused
        fc.hold()

    stop = stop_at_speed(sim, fc, lose_gps_and_hold)
    assert stop.end["mode"] == "GUIDED" and fc.state().flight_mode == "hold"
    assert stop.heading_change_deg < 3.0, stop
