"""Smoke test of the agent against the real simulator over ROS 2: arm, take off, telemetry.

The lead's suites (test_agent_commands.py, test_flight_examples.py) cover every command; this one
only proves the pieces fit: CLI, config, driver factory, command worker, status and telemetry
publishers.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest

from agent.protocol import validate
from tests.support.fleet import flying_stack

DRONE = "drone01"


@pytest.fixture(autouse=True, scope="module")
def _ros() -> Iterator[None]:
    """The probe is an rclpy node in this process (ROS_DOMAIN_ID comes from the root conftest)."""
    import rclpy

    started = not rclpy.ok()
    if started:
        rclpy.init()
    yield
    if started:
        rclpy.try_shutdown()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_agent_arms_takes_off_and_reports_it(tmp_path, autopilot: str) -> None:
    with flying_stack(tmp_path, autopilot, drone_id=DRONE, speedup=4.0) as (_sim, agent, probe):
        telemetry = probe.latest(DRONE)
        assert telemetry is not None
        validate("telemetry", telemetry)
        assert telemetry["armed"] is False
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 20)
        takeoff = probe.send(DRONE, "takeoff", alt=3)
        start = probe.wait_state(takeoff, "start", 15)
        assert start["altitude"] == 3
        probe.wait_state(takeoff, "finish", 60)
        assert probe.states_of(takeoff) == ["start", "finish"]
        for status in probe.statuses:
            validate("status", status)
        up = probe.wait_telemetry(DRONE, lambda t: t["position"]["relative_alt"] > 2.4, 10, "at 3 m")
        assert up["armed"] is True
        assert up["landed_state"] in ("taking_off", "in_air")
        # SIGTERM (what a launcher or systemd sends) stops the agent cleanly.
        assert agent.stop(signal.SIGTERM) == 0
        assert "Agent stopping" in agent.log_path.read_text()
