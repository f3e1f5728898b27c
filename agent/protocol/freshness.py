"""How long a command is valid: a command is executed within its time to live, or not at all.

A command waits on its way to the drone wherever a part of the ground is down: in Redis while the
bridge restarts, in DDS while the link is out. Executed late it is a replay of an operator's
decision made for a situation that has passed (a ``land`` published 43 s after it was sent), so
the bridge checks it before publishing and the agent before executing, against the command's
``timestamp``: stamped by the ground when it accepted the command, on the ground's clock.

The agent compares that stamp with its own clock, so the check assumes the two clocks agree within
a tolerance (NTP or GPS time on the companion computer): a command is refused as ``expired`` once
older than its time to live plus the tolerance, and as ``clock_skew`` when stamped further in the
future than the tolerance (the clocks disagree by more than assumed, and no age can be trusted).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal


@dataclass(frozen=True, slots=True)
class Stale:
    """Why a command is refused: ``reason`` for machines, ``detail`` for people."""

    reason: Literal["expired", "clock_skew"]
    detail: str


def staleness(message: dict[str, Any], now_ms: int, *, ttl_ms: int, tolerance_ms: int) -> Stale | None:
    """None when the command of ``message`` (validated: it has an integer ``timestamp``) may still
    be executed at ``now_ms``; ``ttl_ms`` of 0 disables the check."""
    if ttl_ms <= 0:
        return None
    age = now_ms - message["timestamp"]
    if age > ttl_ms + tolerance_ms:
        return Stale(
            "expired",
            f"the command was {age / 1000:.1f} s old, past its {ttl_ms / 1000:g} s time to live "
            f"(clock tolerance {tolerance_ms / 1000:g} s)",
        )
    if -age > tolerance_ms:
        return Stale(
            "clock_skew",
            f"the command is stamped {-age / 1000:.1f} s in the future: the clocks disagree by more "
            f"than the {tolerance_ms / 1000:g} s tolerance",
        )
    return None
