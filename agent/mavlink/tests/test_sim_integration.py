"""Both drivers flying the real simulator (``python -m agent.sim``) over real UDP and TCP."""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

from agent import geo
from agent.mavlink.driver import CommandRejected, GlobalTarget, Setpoint
from agent.mavlink.tests.simulator import (
    SPEEDUP,
    distance_m,
    heading_error,
    known,
    offset,
    ready,
    take_off,
    wait_for,
)
from agent.mavlink.vehicle import GlobalPosition

pytestmark = pytest.mark.timeout(120)


BOTH_WAYS = [("px4", "udp"), ("ardupilot", "tcp")]
CROSSED = [("px4", "tcp"), ("ardupilot", "udp")]


@pytest.mark.parametrize("flight", BOTH_WAYS, indirect=True, ids=["px4-udp", "ardupilot-tcp"])
def test_it_flies_takeoff_goto_heading_hold_offboard_and_land(flight) -> None:
    sim, fc = flight
    state = ready(fc)
    assert state.autopilot == sim.autopilots[0]
    home = state.home
    with pytest.raises(CommandRejected, match="disarmed"):
        fc.takeoff(10.0)  # refused by the agent: PX4 would accept it and climb at the next arm
    assert sim.truth()["mode"] != "AUTO.TAKEOFF"

    take_off(fc)
    wait_for(fc.state, lambda s: s.flight_mode == "hold", 10.0, "hold after takeoff")

    target = offset(home, 20.0, 0.0, 12.0)
    fc.goto(GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m, yaw_deg=0.0))
    state = wait_for(fc.state, lambda s: distance_m(s.position, target) < 1.0, 30.0, "goto target")
    truth = sim.truth()
    assert distance_m(GlobalPosition(truth["lat"], truth["lon"], truth["alt_amsl"]), target) < 1.5

    fc.set_heading(90.0)
    wait_for(fc.state, lambda s: heading_error(s.heading_deg, 90.0) < 3.0, 15.0, "heading 90")
    assert distance_m(fc.state().position, target) < 1.5

    fc.hold()
    assert wait_for(fc.state, lambda s: s.flight_mode == "hold", 5.0, "hold").armed

    start_east = geo.ned_between(known(home), known(fc.state().position))[1]
    fc.start_offboard(Setpoint("velocity_ned", east_mps=2.0))
    wait_for(fc.state, lambda s: s.flight_mode == "offboard", 5.0, "offboard mode")
    wait_for(
        fc.state,
        lambda s: geo.ned_between(known(home), known(s.position))[1] > start_east + 4.0,
        15.0,
        "moving east under offboard velocity",
    )
    fc.set_setpoint(Setpoint("velocity_ned"))
    fc.stop_offboard()
    wait_for(fc.state, lambda s: s.flight_mode == "hold", 5.0, "hold after offboard")

    fc.land()
    wait_for(fc.state, lambda s: s.flight_mode == "land", 5.0, "land mode")
    wait_for(fc.state, lambda s: not s.armed and s.landed_state == "on_ground", 60.0, "landed, disarmed")


@pytest.mark.parametrize("flight", BOTH_WAYS, indirect=True, ids=["px4-udp", "ardupilot-tcp"])
def test_it_returns_home_above_the_minimum_return_altitude(flight) -> None:
    _sim, fc = flight
    home = ready(fc).home
    take_off(fc, 10.0)
    target = offset(home, 0.0, 30.0, 10.0)
    fc.goto(GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m))
    wait_for(fc.state, lambda s: distance_m(s.position, target) < 1.5, 30.0, "goto before return")

    highest = {"alt": 0.0}
    fc.add_listener(lambda s: highest.__setitem__("alt", max(highest["alt"], s.relative_alt_m)))
    fc.return_to_launch(18.0)
    wait_for(fc.state, lambda s: s.flight_mode == "return_to_launch", 5.0, "return mode")
    wait_for(fc.state, lambda s: not s.armed, 90.0, "landed at home")
    assert highest["alt"] >= 17.0
    assert distance_m(fc.state().position, fc.state().home) < 3.0


@pytest.mark.parametrize("flight", CROSSED, indirect=True, ids=["px4-tcp", "ardupilot-udp"])
def test_a_refused_arm_carries_every_reason_the_autopilot_gave(flight) -> None:
    sim, fc = flight
    ready(fc)
    sim.fault(fault="gps_loss", duration_s=600)
    wait_for(fc.state, lambda s: not s.ready_to_arm, 10.0, "not ready after GPS loss")
    time.sleep(3.0)  # long after the autopilot reported the failing checks
    with pytest.raises(CommandRejected) as error:
        fc.arm()
    reasons = error.value.reason.split("; ")
    if sim.autopilots[0] == "ardupilot":
        # Two STATUSTEXTs in the same instant, both kept.
        assert reasons == ["PreArm: Need Position Estimate", "PreArm: Need 3D Fix"], reasons
    else:
        # PX4 v1.15: the refusal is an EVENT, its reasons the events of a requested report.
        assert reasons[0] == "Arming denied: Resolve system health failures first", reasons
        assert {"GPS fix too low", "No valid global position estimate"} <= set(reasons), reasons
    assert not fc.state().armed


@pytest.mark.parametrize("flight", [("ardupilot", "tcp")], indirect=True, ids=["ardupilot-tcp"])
def test_a_refused_arm_keeps_each_of_several_failed_checks(flight) -> None:
    sim, fc = flight
    ready(fc)
    sim.fault(fault="health_fail", check="accel")
    sim.fault(fault="health_fail", check="gyro")
    wait_for(fc.state, lambda s: not s.ready_to_arm, 10.0, "not ready with failed sensors")
    with pytest.raises(CommandRejected) as error:
        fc.arm()
    assert error.value.reason == "PreArm: Accels not healthy; PreArm: Gyros not healthy"


@pytest.mark.parametrize(
    "flight", BOTH_WAYS + CROSSED, indirect=True, ids=["px4-udp", "ardupilot-tcp", "px4-tcp", "ardupilot-udp"]
)
def test_it_reconnects_after_link_loss_and_streams_resume(flight) -> None:
    sim, fc = flight
    ready(fc)
    sim.fault(fault="link_loss", duration_s=6.0 * SPEEDUP)
    wait_for(fc.state, lambda s: not s.connected, 6.0, "disconnected during link loss")
    wait_for(fc.state, lambda s: s.connected, 20.0, "reconnected after link loss")
    assert_positions_flow(fc)
    fc.arm()
    fc.disarm()


@pytest.mark.parametrize(
    "flight",
    [*BOTH_WAYS, ("ardupilot", "udp")],
    indirect=True,
    ids=["px4-udp", "ardupilot-tcp", "ardupilot-udp"],
)
def test_it_rerequests_streams_and_home_after_a_reboot(flight) -> None:
    sim, fc = flight
    ready(fc)
    sim.fault(fault="reboot")
    time.sleep(1.0)
    # Over UDP a quick reboot leaves no gap for the watchdog: the stale-stream check recovers it.
    assert_positions_flow(fc, within_s=10.0)
    wait_for(fc.state, lambda s: s.connected and s.home is not None, 20.0, "home again after reboot")


def assert_positions_flow(fc: Any, within_s: float = 3.0) -> None:
    """GLOBAL_POSITION_INT keeps arriving (ArduPilot streams only what was asked for)."""
    seen = threading.Event()

    def hook(message: Any) -> None:
        if message.get_type() == "GLOBAL_POSITION_INT":
            seen.set()

    fc.link.message_hooks.append(hook)
    assert seen.wait(within_s), "no GLOBAL_POSITION_INT after the link came back"
