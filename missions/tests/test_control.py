"""Requests to a running mission through Redis (real Redis): what the pump hands to the control,
and how soon."""

from __future__ import annotations

import time

import pytest
import redis

from missions import keys
from missions.control import ControlPump, apply_request, send_request
from missions.engine.api import MissionControl


def test_requests_reach_the_control_within_a_second_in_order(
    redis_url: str, fleet_redis: redis.Redis
) -> None:
    control = MissionControl()
    pump = ControlPump(redis.Redis.from_url(redis_url, decode_responses=True), "m1", control)
    pump.start()
    try:
        sent = time.monotonic()
        send_request(fleet_redis, "m1", "pause")
        event = control.next_event(1.0)
        assert event is not None and event.kind == "pause"
        assert time.monotonic() - sent < 1.0
        send_request(fleet_redis, "m1", "resume")
        send_request(fleet_redis, "m1", "cancel", "unexpected")
        kinds = [getattr(control.next_event(1.0), "kind", None) for _ in range(2)]
        assert kinds == ["resume", "cancel"]
    finally:
        pump.stop()
    assert not fleet_redis.exists(keys.control("m1")), "the list goes with the mission"


def test_a_cancel_carries_its_reason_and_garbage_is_logged_not_applied(
    caplog: pytest.LogCaptureFixture,
) -> None:
    control = MissionControl()
    apply_request(control, '{"kind": "cancel", "reason": "unexpected"}')
    apply_request(control, "not json")
    apply_request(control, '{"kind": "explode"}')
    event = control.next_event(0.1)
    assert event is not None and (event.kind, event.reason) == ("cancel", "unexpected")
    assert control.next_event(0.05) is None
    assert "malformed" in caplog.text and "unknown" in caplog.text
