"""Battery level: drains linearly with time armed and with distance flown.

Mimics jMAVSim when configured so: linear drain over ``full_drain_s`` once armed,
never below ``floor_fraction``, back to full after landing and disarming. A ``battery_drop`` fault
sets the level directly; the floor does not undo it.
"""

from __future__ import annotations

from agent.sim.config import BatteryConfig

CELL_EMPTY_V = 3.5
CELL_FULL_V = 4.2


class Battery:
    __slots__ = ("_per_s", "cfg", "dropped", "fraction")

    def __init__(self, cfg: BatteryConfig):
        self.cfg = cfg
        self.fraction = cfg.start_fraction
        self._per_s = 1.0 / cfg.full_drain_s
        #: A fault forced the level; the floor no longer applies above it.
        self.dropped = False

    def step(self, dt: float, armed: bool, metres: float) -> None:
        if not armed:
            return
        level = self.fraction - self._per_s * dt - self.cfg.drain_per_m * metres
        floor = 0.0 if self.dropped else self.cfg.floor_fraction
        if level < floor:
            level = min(floor, self.fraction)
        self.fraction = max(0.0, level)

    def drop_to(self, fraction: float) -> None:
        self.fraction = fraction
        self.dropped = True

    def landed_and_disarmed(self) -> None:
        if self.cfg.reset_after_landing:
            self.fraction = self.cfg.start_fraction
            self.dropped = False

    @property
    def voltage_v(self) -> float:
        return self.cfg.cells * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * self.fraction)

    @property
    def current_a(self) -> float:
        return 0.0
