"""ArduCopter's mission (AUTO), as AP_Mission and ModeAuto run it.

Item 0 is home. AUTO is entered disarmed with or without a mission; armed it needs one ("Mode
change to AUTO failed: init failed"), and on the ground its first item must be a takeoff ("Auto:
Missing Takeoff Cmd"). The motors stay idle on the ground until the vehicle is "auto armed": by
MISSION_START, or by a guided takeoff since the arm. Each item started is announced ("Mission: 1
Takeoff"); navigation items reached are reported; waypoints count as reached inside WPNAV_RADIUS
and face the next waypoint (WP_YAW_BEHAVIOR). A return item runs RTL inside AUTO. At the end an
airborne vehicle loiters in AUTO and a landed one disarms. A mission item with ``current`` 2 is a
guided goto (dronekit's ``simple_goto``), accepted only in GUIDED; ``current`` 3 changes the
guided target's altitude.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import mission_protocol
from agent.sim.mission_exec import ACTIVE, ExecPolicy
from agent.sim.mission_items import MISSION, RELATIVE_FRAMES, MissionItem
from agent.sim.personalities.base import finite
from agent.sim.personalities.mission_support import MissionSupport

M = mavlink
#: AP_Mission's short names of the commands it announces ("Mission: 2 WP").
COMMAND_NAMES = {
    M.MAV_CMD_NAV_WAYPOINT: "WP",
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
    M.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    M.MAV_CMD_NAV_LOITER_TIME: "LoitTime",
    M.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    M.MAV_CMD_NAV_LOITER_TO_ALT: "LoitAltitude",
    M.MAV_CMD_NAV_TAKEOFF: "Takeoff",
    M.MAV_CMD_NAV_LAND: "Land",
    M.MAV_CMD_NAV_DELAY: "Delay",
    M.MAV_CMD_CONDITION_DELAY: "CondDelay",
    M.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed",
    M.MAV_CMD_DO_SET_HOME: "SetHome",
    M.MAV_CMD_DO_JUMP: "Jump",
}
#: WP_YAW_BEHAVIOR 0: never change the heading.
YAW_NEVER = 0
AUTO = 3


class ArduPilotMission(MissionSupport):
    PROFILE = mission_protocol.ARDUPILOT
    POLICY = ExecPolicy(reached_for_do_items=False, zero_alt_is_current=True, insert_takeoff=False)
    FIRST_SEQ = 1

    def plan_changed(self, plan_type: int) -> None:
        # A mission uploaded while AUTO flies it goes on with the current item where it still exists.
        flying = plan_type == MISSION and self.p.in_mission() and self.runner.state == ACTIVE
        if flying and self.runner.seq - self.FIRST_SEQ < len(self.mission_items()):
            return
        super().plan_changed(plan_type)

    def can_clear(self, plan_type: int) -> bool:
        return not (plan_type == MISSION and self.p.in_mission() and self.runner.state == ACTIVE)

    def acceptance_m(self, item: MissionItem) -> float:
        return max(self.p.params["WPNAV_RADIUS"] / 100.0, 0.05)

    def waypoint_yaw(self, item: MissionItem) -> float | None:
        return self.v.kin.yaw if self.p.params["WP_YAW_BEHAVIOR"] == YAW_NEVER else None

    def takeoff_alt_amsl(self) -> float:
        return self.v.alt_amsl + 1.0

    def mission_takeoff(self, alt_amsl: float) -> None:
        self.p.start_takeoff(alt_amsl)

    def can_leave_ground(self) -> bool:
        return self.v.armed and self.p.auto_armed

    def mission_rtl(self) -> None:
        self.p.fly_rtl()

    def item_started(self, item: MissionItem) -> None:
        self.text(M.MAV_SEVERITY_INFO, f"Mission: {item.seq} {COMMAND_NAMES.get(item.command, '?')}")

    def mission_finished(self, landed: bool) -> None:
        if not landed:
            self.v.start_hold()  # loiter in AUTO
        elif self.v.armed and self.p.land_disarm_at == math.inf:
            self.p.disarm_now()  # landed: safe to disarm (after a land item the timer does it)

    # --- entering AUTO and MISSION_START --------------------------------------------------------
    def can_enter(self) -> bool:
        """ModeAuto's init: disarmed always; armed with a mission, on the ground only when it
        starts with a takeoff."""
        v = self.v
        if not v.armed:
            return True
        if not self.has_mission():
            return False
        if v.landed and not self.runner.starts_with_takeoff():
            self.text(M.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
            return False
        return True

    def mission_start(self, p: tuple) -> int:
        """MAV_CMD_MISSION_START: AUTO and "auto armed"; first/last items are not supported."""
        if (finite(p[0]) and p[0] != 0) or (finite(p[1]) and p[1] != 0):
            return M.MAV_RESULT_DENIED
        if not self.p.set_mode(AUTO):
            return M.MAV_RESULT_FAILED
        self.p.auto_armed = True
        return M.MAV_RESULT_ACCEPTED

    def guided_item(self, item: MissionItem) -> int:
        """dronekit's goto: a MISSION_ITEM with ``current`` 2 (position) or 3 (altitude only)."""
        p, v = self.p, self.v
        if not p.in_guided() or item.command != M.MAV_CMD_NAV_WAYPOINT:
            return M.MAV_MISSION_ERROR
        alt = v.home_alt + item.z if item.frame in RELATIVE_FRAMES else item.z
        if item.current == 3:
            return M.MAV_MISSION_ACCEPTED if p.change_guided_alt(alt) else M.MAV_MISSION_ERROR
        if v.landed:
            return M.MAV_MISSION_ACCEPTED  # the guided controller holds the vehicle on the ground
        return M.MAV_MISSION_ACCEPTED if p.guided_goto(item.lat, item.lon, alt) else M.MAV_MISSION_ERROR

    def current_fields(self) -> tuple[int, int, int, int]:
        in_auto = self.p.in_mission()
        return self.runner.seq, len(self.mission_items()), self.mission_state(in_auto), int(in_auto)
