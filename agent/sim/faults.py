"""Fault injection: the same faults from the fleet file (at a sim time) and from the control socket.

A fault only flips state on the vehicle (a flag with an expiry in sim time); the personality and
the transport read those flags, so a fault looks to the companion computer like the real failure:
no GPS fix, no traffic, a reboot with a new boot time, a pilot taking over in a manual mode.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

from agent.sim.config import FaultSpec
from agent.sim.vehicle import Vehicle

#: How long a rebooting flight controller stays silent (sim seconds).
REBOOT_S = 3.0


class FaultError(ValueError):
    """The fault cannot be applied now; the message says why."""


class FaultState:
    """Per-vehicle fault bookkeeping: the config schedule, a pending reboot, RC hand-back."""

    def __init__(self, vehicle: Vehicle, schedule: tuple[FaultSpec, ...], on_link_reset: Callable[[], None]):
        self.v = vehicle
        self.schedule = sorted(schedule, key=lambda f: f.at_s)
        self.next_index = 0
        self.reboot_at = math.inf
        self.rc_was_active = False
        self.on_link_reset = on_link_reset

    def apply(self, spec: FaultSpec) -> None:
        v = self.v
        p = spec.params
        now = v.now
        clear = p.get("clear", False)
        until = now + p["duration_s"] if "duration_s" in p else math.inf
        t = spec.type
        if t == "battery_drop":
            v.battery.drop_to(p["fraction"])
        elif t == "gps_loss":
            v.gps_lost_until = -1.0 if clear else until
        elif t == "link_loss":
            v.link_down_until = -1.0 if clear else until
        elif t == "reboot":
            if not v.landed and not p.get("force", False):
                raise FaultError("vehicle is in the air; pass force: true to reboot anyway")
            self.reboot_at = now + REBOOT_S
            v.link_down_until = max(v.link_down_until, self.reboot_at)
            self.on_link_reset()
        elif t == "rc_takeover":
            if clear:
                v.rc_until = -1.0
                self._rc_check()
            else:
                v.rc_until = until
                self.rc_was_active = True
                v.personality.rc_takeover(True)
        elif t == "health_fail":
            if clear:
                v.health_failed.pop(p["check"], None)
            else:
                v.health_failed[p["check"]] = until
        elif t == "wind":
            v.set_wind(p["speed_mps"], p["direction_deg"])
        else:  # pragma: no cover - config validation rejects unknown types
            raise FaultError(f"unknown fault {t!r}")

    def _rc_check(self) -> None:
        if self.rc_was_active and not self.v.rc_active:
            self.rc_was_active = False
            self.v.personality.rc_takeover(False)

    def tick(self) -> None:
        v = self.v
        while self.next_index < len(self.schedule) and self.schedule[self.next_index].at_s <= v.now:
            spec = self.schedule[self.next_index]
            self.next_index += 1
            # A scheduled reboot while flying without force is skipped, like a refused command.
            with contextlib.suppress(FaultError):
                self.apply(spec)
        if self.rc_was_active:
            self._rc_check()
        if v.now >= self.reboot_at:
            self.reboot_at = math.inf
            v.reset_after_reboot()
            v.personality.boot()
