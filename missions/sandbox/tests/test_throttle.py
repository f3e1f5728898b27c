"""The trace's rate limit keeps each subroutine's latest step."""

from __future__ import annotations

from missions.sandbox.throttle import TraceThrottle


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_steps_within_the_budget_pass_and_the_rest_keep_the_latest_per_subroutine() -> None:
    clock = Clock()
    throttle = TraceThrottle(rate=1.0, clock=clock)  # burst of 2
    for line in range(1, 7):
        throttle.offer((line, line, "main"))
    throttle.offer((7, 70, "other"))
    assert throttle.take() == [(1, 1, "main"), (2, 2, "main")]
    assert throttle.coalesced == 3  # lines 3, 4, 5 were replaced by 6
    clock.now = 1.0
    assert throttle.take() == [(6, 6, "main")]
    assert throttle.flush() == [(7, 70, "other")]
    assert throttle.take() == []
