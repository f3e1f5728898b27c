"""System statuses (docs/reference.md) from transitions the agent did not ask for, and link loss."""

from __future__ import annotations

import pytest

from agent.control.tests.fakes import Rig


@pytest.fixture
def rig() -> Rig:
    return Rig()


def test_it_reports_disconnect_then_connect_and_cancels_the_running_command(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.634, lon=-8.66, cmdId="g")
    rig.take()
    rig.fc.set(connected=False)
    rig.tick()
    assert rig.take() == [("system", "disconnect"), ("goto", "cancel")]
    assert rig.last()["reason"] == "flight controller disconnected"
    rig.tick()
    assert rig.take() == []
    rig.fc.set(connected=True)
    rig.tick()
    assert [m["state"] for m in rig.published] == ["connect"]


def test_an_automatic_disarm_is_a_system_status(rig: Rig) -> None:
    rig.send("arm")
    rig.tick()
    rig.take()
    rig.fc.set(armed=False)  # ArduPilot disarms ~10 s after arming on the ground
    rig.tick()
    assert rig.take() == [("system", "disarm")]


def test_an_automatic_return_is_a_system_status_and_cancels_the_goto(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.take()
    rig.fc.set(flight_mode="return_to_launch")
    rig.tick()
    assert rig.take() == [("system", "return"), ("goto", "cancel")]
    rig.tick()
    assert rig.take() == []


def test_a_requested_return_is_not_reported_as_automatic(rig: Rig) -> None:
    rig.flying()
    rig.send("return")
    rig.tick()
    assert rig.take() == [("return", "start")]


def test_offboard_ended_by_the_autopilot_stops_the_command(rig: Rig) -> None:
    rig.flying()
    rig.send("velocity_body", forward=2)
    rig.tick()
    rig.fc.set(flight_mode="hold")  # e.g. PX4's offboard setpoint timeout
    rig.tick()
    assert rig.take() == [("velocity_body", "start"), ("system", "stop_offboard"), ("velocity_body", "stop")]


def test_the_rc_taking_over_is_start_manual_and_giving_back_is_stop_manual(rig: Rig) -> None:
    rig.flying()
    rig.send("velocity_ned", north=1)
    rig.tick()
    rig.take()
    rig.fc.set(manual=True, flight_mode="posctl")
    rig.tick()
    assert rig.take() == [("system", "start_manual"), ("velocity_ned", "stop")]
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.tick()
    assert rig.take() == [("goto", "start"), ("system", "stop_manual")]


def test_the_ardupilot_boot_mode_is_not_manual_control() -> None:
    rig = Rig()
    rig.fc.set(connected=False)
    rig.tick()
    rig.take()
    rig.fc.set(connected=True, manual=True, flight_mode="stabilized", autopilot="ardupilot")
    rig.tick()
    rig.tick()
    assert rig.take() == []
    rig.send("arm")
    rig.tick()
    assert rig.take() == [("arm", "success")]


def test_an_automatic_landing_cancels_the_goto(rig: Rig) -> None:
    rig.flying()
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.take()
    rig.fc.set(flight_mode="land")  # battery failsafe
    rig.tick()
    assert rig.take() == [("goto", "cancel")]
    assert rig.last()["reason"] == "automatic landing"


# ---------------------------------------------------------------- link loss


def _silence(rig: Rig, seconds: float) -> None:
    rig.tick(seconds)


def test_link_loss_before_any_ground_message_does_nothing(rig: Rig) -> None:
    rig.fc.set(armed=True)
    rig.fc.climb(10.0)
    _silence(rig, 100.0)
    assert ("system", "link_loss") not in rig.states()


@pytest.mark.parametrize(
    ("action", "call"), [("hold", "hold"), ("return", "return_to_launch"), ("land", "land")]
)
def test_link_loss_applies_the_configured_action_once(action: str, call: str) -> None:
    rig = Rig(linkLossAction=action, linkLossTimeoutS=5)
    rig.flying()
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.take()
    calls_before = len(rig.fc.calls)
    _silence(rig, 4.9)
    assert rig.take() == []
    _silence(rig, 0.2)
    assert rig.take() == [("system", "link_loss"), ("goto", "cancel")]
    link_loss = next(m for m in rig.history if m.get("state") == "link_loss")
    assert link_loss["action"] == action
    assert link_loss["component"] == "system"
    assert rig.fc.names()[calls_before:] == [call]
    _silence(rig, 30.0)
    assert rig.take() == []
    assert rig.fc.names()[calls_before:] == [call]


def test_the_link_loss_return_is_not_reported_as_automatic() -> None:
    rig = Rig(linkLossAction="return", linkLossTimeoutS=5)
    rig.flying()
    rig.take()
    _silence(rig, 6.0)
    rig.tick()
    assert rig.take() == [("system", "link_loss")]


def test_heartbeats_keep_the_link_alive_and_a_restored_link_does_not_resume() -> None:
    rig = Rig(linkLossAction="hold", linkLossTimeoutS=5)
    rig.flying()
    rig.take()
    for _ in range(5):
        _silence(rig, 3.0)
        rig.core.handle_raw_heartbeat('{"source": "ground", "timestamp": 1}')
    assert rig.take() == []
    _silence(rig, 6.0)
    assert rig.take() == [("system", "link_loss")]
    calls = len(rig.fc.calls)
    rig.core.handle_raw_heartbeat('{"source": "ground", "timestamp": 2}')
    rig.tick()
    assert rig.fc.calls[calls:] == []
    # A second silence is a second loss.
    _silence(rig, 6.0)
    assert rig.take() == [("system", "link_loss")]


def test_an_invalid_heartbeat_does_not_count_as_ground_activity() -> None:
    rig = Rig(linkLossTimeoutS=5)
    rig.flying()
    rig.take()
    _silence(rig, 4.0)
    rig.core.handle_raw_heartbeat('{"timestamp": "now"}')
    _silence(rig, 2.0)
    assert rig.take() == [("system", "link_loss")]
    assert rig.core.counters["invalid_heartbeat"] == 1


def test_link_loss_on_the_ground_or_in_manual_control_does_nothing() -> None:
    rig = Rig(linkLossTimeoutS=5)
    rig.send("arm")
    _silence(rig, 10.0)
    assert ("system", "link_loss") not in rig.states()
    rig.fc.climb(10.0)
    rig.fc.set(manual=True, flight_mode="posctl")
    _silence(rig, 10.0)
    assert ("system", "link_loss") not in rig.states()


def test_link_loss_timeout_zero_disables_the_watchdog() -> None:
    rig = Rig(linkLossTimeoutS=0)
    rig.flying()
    _silence(rig, 1000.0)
    assert ("system", "link_loss") not in rig.states()


def test_link_loss_does_not_interrupt_a_landing() -> None:
    rig = Rig(linkLossAction="return", linkLossTimeoutS=5)
    rig.flying()
    rig.send("land")
    rig.take()
    calls = len(rig.fc.calls)
    _silence(rig, 6.0)
    assert rig.take() == [("system", "link_loss")]
    assert rig.fc.calls[calls:] == []
    assert rig.core.running is not None and rig.core.running.name == "land"


def test_a_landing_that_shows_up_after_the_cancel_is_not_an_automatic_landing(rig: Rig) -> None:
    rig.flying()
    rig.send("land")
    rig.send("cancel")
    rig.fc.set(flight_mode="land")  # the LAND heartbeat arrives after the cancel was accepted
    rig.tick()
    rig.fc.set(flight_mode="hold")
    rig.tick()
    rig.send("goto", lat=40.634, lon=-8.66)
    assert rig.take() == [("land", "start"), ("land", "cancel"), ("cancel", "success"), ("goto", "start")]


def test_an_automatic_landing_long_after_a_cancelled_one_is_still_noticed(rig: Rig) -> None:
    rig.flying()
    rig.send("land")
    rig.send("cancel")
    rig.tick(5.0)
    rig.send("goto", lat=40.634, lon=-8.66)
    rig.take()
    rig.fc.set(flight_mode="land")
    rig.tick()
    assert rig.take() == [("goto", "cancel")]
