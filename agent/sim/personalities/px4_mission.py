"""PX4's mission, as its navigator flies it (v1.15).

AUTO.MISSION needs an uploaded mission; disarmed it waits for the arm, on the ground without a
takeoff item it first climbs to the first item's altitude (at least MIS_TAKEOFF_ALT). A waypoint is
reached inside its acceptance radius (param2, else NAV_ACC_RAD) and faces its yaw (param4, degrees;
NaN: the direction of flight, MPC_YAW_MODE 0). Every item reached is reported; MISSION_CURRENT goes
out at 1 Hz and on each change, and the last item reached is repeated with it ten times. A return
item switches to AUTO.RTL. At the end the vehicle holds where it is ("Mission finished,
loitering", staying in AUTO.MISSION) or, after a landing, says "Mission finished, landed".
MISSION_START switches to AUTO.MISSION and arms.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import mission_protocol
from agent.sim.mission_exec import ExecPolicy
from agent.sim.mission_items import MISSION, MissionItem
from agent.sim.personalities.mission_support import MissionSupport

M = mavlink
UINT16_MAX = 0xFFFF
#: PX4 sends the last MISSION_ITEM_REACHED again with this many MISSION_CURRENTs.
REACHED_REPEATS = 10


class Px4Mission(MissionSupport):
    PROFILE = mission_protocol.PX4
    POLICY = ExecPolicy(reached_for_do_items=True, zero_alt_is_current=False, insert_takeoff=True)

    def __init__(self, personality):
        super().__init__(personality)
        self.last_reached = -1
        self.reached_repeats = 0

    def plan_changed(self, plan_type: int) -> None:
        super().plan_changed(plan_type)
        if plan_type == MISSION:
            self.last_reached, self.reached_repeats = -1, 0

    def acceptance_m(self, item: MissionItem) -> float:
        if item.command == M.MAV_CMD_NAV_WAYPOINT and math.isfinite(item.param2) and item.param2 > 0:
            return item.param2
        return self.p.params["NAV_ACC_RAD"]

    def waypoint_yaw(self, item: MissionItem) -> float | None:
        return math.radians(item.param4) if math.isfinite(item.param4) else None

    def takeoff_alt_amsl(self) -> float:
        return self.v.home_alt + self.p.params["MIS_TAKEOFF_ALT"]

    def mission_rtl(self) -> None:
        self.p.mission_return()

    def item_reached(self, seq: int) -> None:
        super().item_reached(seq)
        self.last_reached, self.reached_repeats = seq, REACHED_REPEATS

    def mission_finished(self, landed: bool) -> None:
        if landed:
            self.text(M.MAV_SEVERITY_INFO, "Mission finished, landed")
        else:
            self.text(M.MAV_SEVERITY_INFO, "Mission finished, loitering")
            self.v.start_hold()

    def current_fields(self) -> tuple[int, int, int, int]:
        count = self.protocol.count(MISSION)
        return self.runner.seq, count if count else UINT16_MAX, self.mission_state(self.p.in_mission()), 0

    def send_periodic(self) -> None:
        """The 1 Hz MISSION_CURRENT, with the last MISSION_ITEM_REACHED repeated a few times."""
        self.send_current()
        if self.reached_repeats > 0 and self.last_reached >= 0:
            self.reached_repeats -= 1
            self.v.mav.mission_item_reached_send(self.last_reached)
