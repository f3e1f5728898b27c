"""The six directions a mission names: ``move(d, forward, 5 * m)``, ``turn(d, left)``."""

from __future__ import annotations


class Direction:
    """A direction relative to a drone: its ``move`` argument name and the turn it stands for."""

    __slots__ = ("name", "turn_deg")

    def __init__(self, name: str, turn_deg: float | None):
        self.name, self.turn_deg = name, turn_deg

    def __repr__(self) -> str:
        return self.name


forward = Direction("forward", 0.0)
backward = Direction("backward", 180.0)
right = Direction("right", 90.0)
left = Direction("left", -90.0)
up = Direction("up", None)
down = Direction("down", None)
DIRECTIONS = {d.name: d for d in (forward, backward, right, left, up, down)}
