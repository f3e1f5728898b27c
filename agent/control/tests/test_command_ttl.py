"""The agent executes a command within its time to live only (agent/protocol/freshness.py):
one published late (a ground that was down, a link that held it) fails with ``expired``."""

from __future__ import annotations

import json

from agent.control.tests.fakes import Rig
from agent.protocol import now_ms


def _send_at(rig: Rig, timestamp: int, cmd: str = "arm") -> None:
    message = {"droneId": "drone01", "timestamp": timestamp, "mode": "action", "cmd": cmd, "cmdId": "c1"}
    rig.core.handle_raw_command(json.dumps(message))


def test_an_expired_command_fails_with_the_reason_and_is_not_executed() -> None:
    rig = Rig(commandTtlMs=5000, clockToleranceMs=2000)
    _send_at(rig, now_ms() - 43_000)
    assert rig.states() == [("arm", "failure")]
    status = rig.last()
    assert (status["reason"], status["cmdId"]) == ("expired", "c1")
    assert "43." in status["detail"]
    assert rig.fc.calls == []
    assert rig.core.counters["expired_command"] == 1


def test_a_command_stamped_beyond_the_clock_tolerance_in_the_future_is_refused() -> None:
    rig = Rig(commandTtlMs=5000, clockToleranceMs=2000)
    _send_at(rig, now_ms() + 60_000)
    assert rig.last()["reason"] == "clock_skew"
    assert rig.fc.calls == []


def test_a_command_within_the_tolerance_is_executed() -> None:
    rig = Rig(commandTtlMs=5000, clockToleranceMs=2000)
    _send_at(rig, now_ms() - 6000)  # older than the TTL, but within TTL + tolerance
    assert rig.states() == [("arm", "success")]


def test_a_time_to_live_of_zero_leaves_the_check_to_the_ground() -> None:
    rig = Rig(commandTtlMs=0)
    _send_at(rig, 1)
    assert rig.states() == [("arm", "success")]
