"""Flying the stored mission in the firmware's mission mode (PX4 AUTO.MISSION, Copter AUTO).

One item runs at a time, in sequence: a takeoff climbs, a waypoint or loiter flies to its position
and counts as reached inside the acceptance radius (then waits its hold or loiter time; an
unlimited loiter waits until the mission is changed or left), a land item flies to its position and
descends, a return runs the firmware's RTL; delays wait, a speed change, a jump and a home change
act at once, other commands (camera, gimbal, servo, ROI) are passed over. Each item reached is
reported (MISSION_ITEM_REACHED) and the next one announced (MISSION_CURRENT) through the host
personality, which also decides what the end of the mission means for its firmware.

Not simulated: the path between waypoints is a straight line at cruise speed (no spline, no
corner cutting beyond the acceptance radius), LOITER_TURNS does not circle (its position is
reached and the mission goes on), and ArduPilot runs a DO item when it is reached, not while the
preceding navigation item flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.mission_items import MissionItem

M = mavlink
#: Commands below this are navigation commands (MAV_CMD_NAV_LAST).
NAV_LAST = 95
POSITION_ITEMS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_SPLINE_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_LOITER_TURNS,
        M.MAV_CMD_NAV_LOITER_TO_ALT,
    }
)
#: Vertical acceptance of a waypoint, metres.
ALT_ACCEPT_M = 1.0
#: A land item's position counts as reached within this, then the descent starts.
LAND_APPROACH_M = 1.0
NOT_STARTED, ACTIVE, COMPLETE = "not_started", "active", "complete"


@dataclass(frozen=True)
class ExecPolicy:
    """Where the firmwares differ in running a mission."""

    #: PX4 reports every item reached; ArduPilot only navigation items.
    reached_for_do_items: bool
    #: ArduPilot: altitude 0 keeps the current altitude.
    zero_alt_is_current: bool
    #: PX4: started on the ground without a takeoff item, the mission climbs first.
    insert_takeoff: bool


class RunnerHost(Protocol):
    """What the runner needs from its personality."""

    def mission_items(self) -> list[MissionItem]: ...

    def acceptance_m(self, item: MissionItem) -> float: ...

    def waypoint_yaw(self, item: MissionItem) -> float | None: ...

    def mission_takeoff(self, alt_amsl: float) -> None: ...

    def takeoff_alt_amsl(self) -> float: ...

    def can_leave_ground(self) -> bool: ...

    def mission_rtl(self) -> None: ...

    def home_changed(self) -> None: ...

    def item_started(self, item: MissionItem) -> None: ...

    def item_reached(self, seq: int) -> None: ...

    def current_changed(self, seq: int) -> None: ...

    def mission_finished(self, landed: bool) -> None: ...


class MissionRunner:
    """The mission state of one vehicle: current item, progress, jump counters."""

    def __init__(self, vehicle, host: RunnerHost, policy: ExecPolicy, first_seq: int):
        self.v = vehicle
        self.host = host
        self.policy = policy
        self.first_seq = first_seq
        self.seq = first_seq
        self.state = NOT_STARTED
        self.phase = "start"
        self.hold_until = 0.0
        self.target: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.jumps: dict[int, int] = {}

    # --- control ------------------------------------------------------------------------------
    def reset(self) -> None:
        """A new (or cleared) mission: start again from its first item."""
        self.seq, self.state, self.phase, self.jumps = self.first_seq, NOT_STARTED, "start", {}

    def restart_if_complete(self) -> None:
        """Entering the mission mode again after the end starts over."""
        if self.state == COMPLETE:
            self.reset()

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT: the item to fly next (re-flown if it is the current one)."""
        if not self.first_seq <= seq < self.first_seq + len(self.host.mission_items()):
            return False
        self.seq, self.phase = seq, "start"
        if self.state == COMPLETE:
            self.state = NOT_STARTED
        self.host.current_changed(seq)
        return True

    def pause(self) -> None:
        """Left the mission mode: the current item is flown again from its start on return."""
        if self.state != COMPLETE:
            self.phase = "start"

    def has_items(self) -> bool:
        return bool(self.host.mission_items())

    def starts_with_takeoff(self) -> bool:
        items = self.host.mission_items()
        return bool(items) and items[0].command == M.MAV_CMD_NAV_TAKEOFF

    # --- per step -----------------------------------------------------------------------------
    def tick(self) -> None:
        """Advance the mission; call only while the vehicle is in its mission mode."""
        if self.state == COMPLETE or not self.host.mission_items():
            return
        item = self._current_item()
        if item is None:
            self._finish()
            return
        if self.phase == "start":
            if not self.v.armed:
                return  # a mission waits for the arm
            self.state = ACTIVE
            self._begin(item)
        else:
            self._progress(item)

    def _current_item(self) -> MissionItem | None:
        index = self.seq - self.first_seq
        items = self.host.mission_items()
        return items[index] if 0 <= index < len(items) else None

    # --- starting an item ---------------------------------------------------------------------
    def _begin(self, item: MissionItem) -> None:
        v, cmd = self.v, item.command
        self.host.item_started(item)
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            self._begin_takeoff(item)
        elif cmd in POSITION_ITEMS:
            if v.landed:
                self._leave_ground(item)
                return
            n, e, alt = self._position(item)
            self.target = (n, e, alt)
            v.goto_local(n, e, alt, None, self.host.waypoint_yaw(item))
            self.phase = "fly"
        elif cmd == M.MAV_CMD_NAV_LAND:
            n, e, _alt = self._position(item)
            self.target = (n, e, v.alt_amsl)
            if not v.landed and math.hypot(n - v.kin.n, e - v.kin.e) > LAND_APPROACH_M:
                v.goto_local(n, e, v.alt_amsl, None, None)
                self.phase = "approach"
            else:
                self._descend()
        elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.host.mission_rtl()
            self.phase = "rtl"
        elif cmd in (M.MAV_CMD_NAV_DELAY, M.MAV_CMD_CONDITION_DELAY):
            self.hold_until = v.now + max(0.0, item.param1 if math.isfinite(item.param1) else 0.0)
            self.phase = "wait"
        elif cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(item.param2) and item.param2 > 0:
                v.cruise_speed = min(item.param2, v.kin.max_speed)
                if v.task == "goto":
                    v.kin.h_speed = v.cruise_speed
            self._done(item)
        elif cmd == M.MAV_CMD_DO_JUMP:
            self._jump(item)
        elif cmd == M.MAV_CMD_DO_SET_HOME:
            self._set_home(item)
            self._done(item)
        else:
            self._done(item)

    def _begin_takeoff(self, item: MissionItem) -> None:
        v = self.v
        alt = self._alt(item, self.host.takeoff_alt_amsl())
        self.target = (v.kin.n, v.kin.e, alt)
        if v.landed:
            if not self.host.can_leave_ground():
                self.phase = "start"  # motors stay idle until the firmware allows the climb
                return
            self.host.mission_takeoff(alt)
        elif v.alt_amsl < alt - ALT_ACCEPT_M:
            v.goto_local(v.kin.n, v.kin.e, alt, None, v.kin.yaw)
        self.phase = "takeoff"

    def _leave_ground(self, item: MissionItem) -> None:
        """A position item on the ground: PX4 climbs first; ArduPilot's controller lifts off."""
        v = self.v
        if not self.host.can_leave_ground():
            self.phase = "start"
            return
        _n, _e, alt = self._position(item)
        if self.policy.insert_takeoff:
            climb_to = max(alt, self.host.takeoff_alt_amsl())
            self.target = (v.kin.n, v.kin.e, climb_to)
            self.host.mission_takeoff(climb_to)
            self.phase = "climb"
        else:
            n, e, alt = self._position(item)
            self.target = (n, e, alt)
            v.goto_local(n, e, alt, None, self.host.waypoint_yaw(item))
            self.phase = "fly"

    def _descend(self) -> None:
        if not self.v.landed:
            self.v.start_land()
        self.phase = "land"

    def _jump(self, item: MissionItem) -> None:
        repeat = int(item.param2) if math.isfinite(item.param2) else 0
        done = self.jumps.get(item.seq, 0)
        target = int(item.param1) if math.isfinite(item.param1) else -1
        items = self.host.mission_items()
        if (repeat < 0 or done < repeat) and self.first_seq <= target < self.first_seq + len(items):
            self.jumps[item.seq] = done + 1
            self._goto_seq(target)
        else:
            self._done(item)

    def _set_home(self, item: MissionItem) -> None:
        v = self.v
        if item.param1 == 1 or not item.has_position:
            v.home_n, v.home_e, v.home_alt = v.kin.n, v.kin.e, v.alt_amsl
        else:
            v.home_n, v.home_e = v.frame.to_local(item.lat, item.lon)
            v.home_alt = item.z
        self.host.home_changed()

    # --- progress -----------------------------------------------------------------------------
    def _progress(self, item: MissionItem) -> None:
        v, phase = self.v, self.phase
        if phase == "fly":
            n, e, alt = self.target
            k = v.kin
            if (
                math.hypot(n - k.n, e - k.e) <= self.host.acceptance_m(item)
                and abs(alt - v.alt_amsl) <= ALT_ACCEPT_M
            ):
                self._arrived(item)
        elif phase in ("takeoff", "climb"):
            if v.task != "takeoff" and v.alt_amsl >= self.target[2] - ALT_ACCEPT_M:
                if phase == "climb":
                    self._begin(item)
                else:
                    self._done(item)
        elif phase == "approach":
            n, e, _ = self.target
            if math.hypot(n - v.kin.n, e - v.kin.e) <= LAND_APPROACH_M:
                self._descend()
        elif phase in ("land", "rtl"):
            if v.landed:
                self._done(item)
        elif phase == "wait" and v.now >= self.hold_until:
            self._done(item)

    def _arrived(self, item: MissionItem) -> None:
        cmd = item.command
        if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
            self.phase = "loiter"  # until the mission is changed or left
            return
        hold = item.param1 if cmd in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME) else 0.0
        if math.isfinite(hold) and hold > 0:
            self.hold_until = self.v.now + hold
            self.phase = "wait"
        else:
            self._done(item)

    def _done(self, item: MissionItem) -> None:
        if self.policy.reached_for_do_items or item.command < NAV_LAST:
            self.host.item_reached(item.seq)
        self._goto_seq(self.seq + 1)

    def _goto_seq(self, seq: int) -> None:
        """Make ``seq`` current; past the last item the mission ends there (current stays last)."""
        if not self.first_seq <= seq < self.first_seq + len(self.host.mission_items()):
            self._finish()
            return
        self.seq, self.phase = seq, "start"
        self.host.current_changed(seq)

    def _finish(self) -> None:
        if self.state != COMPLETE:
            self.state = COMPLETE
            self.host.mission_finished(self.v.landed)

    # --- geometry -----------------------------------------------------------------------------
    def _alt(self, item: MissionItem, default: float) -> float:
        """The item's altitude AMSL; ``default`` when it has none."""
        v = self.v
        if not math.isfinite(item.z) or not item.is_global:
            return default
        if item.z == 0 and self.policy.zero_alt_is_current:
            return v.alt_amsl if not v.landed else default
        return v.home_alt + item.z if item.relative_alt else item.z

    def _position(self, item: MissionItem) -> tuple[float, float, float]:
        """Local north/east and altitude AMSL of the item; "here" without a latitude/longitude."""
        v = self.v
        if item.has_position:
            n, e = v.frame.to_local(item.lat, item.lon)
        else:
            n, e = v.kin.n, v.kin.e
        return n, e, self._alt(item, v.alt_amsl)
