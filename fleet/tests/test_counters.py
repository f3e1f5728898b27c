"""Counters and the rate-limited log (pure logic, a fake clock)."""

from __future__ import annotations

import logging
import threading

import pytest

from fleet.bridge.counters import Counters, RateLimitedLog


def test_take_returns_the_increments_since_the_last_take_and_totals_keep_counting() -> None:
    counters = Counters()

    def count() -> None:
        for _ in range(1000):
            counters.incr("a")

    threads = [threading.Thread(target=count) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    counters.incr("b", 5)
    assert counters.take() == {"a": 4000, "b": 5}
    counters.incr("a")
    assert counters.take() == {"a": 1}
    assert counters.take() == {}
    assert counters.totals() == {"a": 4001, "b": 5}


def test_the_log_says_how_many_similar_lines_it_suppressed(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    limited = RateLimitedLog(logging.getLogger("t"), interval_s=5, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, "t"):
        assert limited.log(logging.WARNING, "k", "bad") is True
        for _ in range(100):
            assert limited.log(logging.WARNING, "k", "bad") is False
        assert limited.log(logging.WARNING, "other", "else") is True
        now[0] = 5.0
        assert limited.log(logging.WARNING, "k", "bad") is True
    assert [r.getMessage() for r in caplog.records] == [
        "bad",
        "else",
        "bad (100 similar messages suppressed)",
    ]
