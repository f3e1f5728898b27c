"""A command's time to live, with the clock tolerance between the ground and the drone."""

from __future__ import annotations

from agent.protocol.freshness import staleness

NOW = 1_000_000


def _at(timestamp: int) -> dict:
    return {"droneId": "d", "timestamp": timestamp, "mode": "action", "cmd": "land"}


def test_a_command_within_its_time_to_live_and_the_tolerance_is_fresh() -> None:
    assert staleness(_at(NOW), NOW, ttl_ms=5000, tolerance_ms=2000) is None
    assert staleness(_at(NOW - 7000), NOW, ttl_ms=5000, tolerance_ms=2000) is None
    assert staleness(_at(NOW + 2000), NOW, ttl_ms=5000, tolerance_ms=2000) is None


def test_an_older_command_is_expired_saying_how_old() -> None:
    stale = staleness(_at(NOW - 43_000), NOW, ttl_ms=5000, tolerance_ms=2000)
    assert stale is not None and stale.reason == "expired"
    assert "43.0 s old" in stale.detail and "5 s time to live" in stale.detail


def test_a_command_from_the_future_beyond_the_tolerance_is_a_clock_skew() -> None:
    stale = staleness(_at(NOW + 2001), NOW, ttl_ms=5000, tolerance_ms=2000)
    assert stale is not None and stale.reason == "clock_skew"
    assert "in the future" in stale.detail


def test_a_time_to_live_of_zero_disables_the_check() -> None:
    assert staleness(_at(0), NOW, ttl_ms=0, tolerance_ms=0) is None
