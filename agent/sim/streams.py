"""Which telemetry messages a vehicle sends and when, in simulated time.

The personality supplies the defaults (PX4: on, like its onboard link profile; ArduPilot: all off
until requested). ``SET_MESSAGE_INTERVAL`` semantics follow the MAVLink spec: -1 disables, 0 restores
the default, otherwise the interval in microseconds.
"""

from __future__ import annotations


class StreamTable:
    """Parallel lists so the per-step check is a tight loop without allocation."""

    __slots__ = ("_phase", "defaults", "ids", "next_due", "periods")

    def __init__(self, defaults: dict[int, float], phase_s: float = 0.0):
        #: msg id -> rate in Hz (0: off).
        self.defaults = dict(defaults)
        self._phase = phase_s
        self.ids: list[int] = []
        self.periods: list[float] = []
        self.next_due: list[float] = []
        self.reset(0.0)

    def reset(self, now: float) -> None:
        self.ids, self.periods, self.next_due = [], [], []
        for msg_id, hz in self.defaults.items():
            if hz > 0:
                self._put(msg_id, 1.0 / hz, now)

    def _put(self, msg_id: int, period: float, now: float) -> None:
        due = now + (self._phase % period)
        if msg_id in self.ids:
            i = self.ids.index(msg_id)
            self.periods[i] = period
            self.next_due[i] = min(self.next_due[i], due)
        else:
            self.ids.append(msg_id)
            self.periods.append(period)
            self.next_due.append(due)

    def remove(self, msg_id: int) -> None:
        if msg_id in self.ids:
            i = self.ids.index(msg_id)
            del self.ids[i], self.periods[i], self.next_due[i]

    def set_interval_us(self, msg_id: int, interval_us: float, now: float) -> None:
        if interval_us < 0:
            self.remove(msg_id)
        elif interval_us == 0:
            hz = self.defaults.get(msg_id, 0.0)
            if hz > 0:
                self._put(msg_id, 1.0 / hz, now)
            else:
                self.remove(msg_id)
        else:
            self._put(msg_id, interval_us / 1e6, now)

    def set_rate_hz(self, msg_id: int, hz: float, now: float) -> None:
        if hz <= 0:
            self.remove(msg_id)
        else:
            self._put(msg_id, 1.0 / hz, now)

    def interval_us(self, msg_id: int) -> int:
        """As MESSAGE_INTERVAL reports it: -1 when off."""
        if msg_id in self.ids:
            return int(self.periods[self.ids.index(msg_id)] * 1e6)
        return -1

    def collect_due(self, now: float, out: list[int]) -> None:
        """Append the ids due at ``now`` to ``out`` and schedule their next send."""
        nd = self.next_due
        for i in range(len(nd)):
            if nd[i] <= now:
                out.append(self.ids[i])
                nxt = nd[i] + self.periods[i]
                # After a stall, skip missed sends instead of bursting them.
                nd[i] = nxt if nxt > now else now + self.periods[i]
