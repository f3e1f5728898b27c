"""PX4 multicopter as a companion computer sees it on the onboard link (v1.15 behaviour).

ACK results mirror PX4 Commander (src/modules/commander/Commander.cpp, ``handle_command``):
- COMPONENT_ARM_DISARM: ``arm()`` returns TRANSITION_DENIED when pre-flight checks fail (or, for a
  disarm, when not landed) and Commander answers ``VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED``. The
  reason is an EVENT, not a STATUSTEXT (see ``px4_health.py``).
- Boot: no position (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, HOME_POSITION) and no arming until the
  estimator converged (``ready_after_s``; 30-45 s on SITL).
- NAV_TAKEOFF: Commander only requests the AUTO_TAKEOFF mode, which v1.15 allows while disarmed: the
  vehicle stays on the ground in TAKEOFF and the next arm climbs at once. Without a position
  estimate the transition is refused: TEMPORARILY_REJECTED.
- DO_REPOSITION: without the MAV_DO_REPOSITION_FLAGS_CHANGE_MODE bit in param2 Commander answers
  UNSUPPORTED; otherwise it switches to AUTO_LOITER and the navigator flies to the target. A
  reposition runs *inside* AUTO_LOITER, so switching to AUTO_LOITER does not stop it; latitude,
  longitude and altitude all NaN is the navigator's pause: stop where braking ends, keep the heading.
  Its yaw (param4) is read in radians, and the vehicle yaws to it the shortest way.
- Entering AUTO_LOITER from another mode (or a failsafe hold) also stops at the braking point.
- DO_SET_MODE: a denied transition (e.g. OFFBOARD without a setpoint stream) is TEMPORARILY_REJECTED.
- NAV_LAND is always allowed (forced transition); MAV_CMD_CONDITION_YAW is not handled: UNSUPPORTED.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.mavlink import libevents
from agent.sim.message_answers import Px4Answers
from agent.sim.params import PX4_PARAMS
from agent.sim.personalities.base import (
    ACCEPTED,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    Command,
    Personality,
    finite,
)
from agent.sim.personalities.px4_health import CHECK_EVENTS, EventSender, HealthReport, check_events
from agent.sim.personalities.px4_mission import Px4Mission
from agent.sim.personalities.setpoints import apply_attitude, apply_local_ned

M = mavlink

MANUAL, ALTCTL, POSCTL, AUTO, ACRO, OFFBOARD, STABILIZED = 1, 2, 3, 4, 5, 6, 7
READY, TAKEOFF, LOITER, MISSION, RTL, LAND = 1, 2, 3, 4, 5, 6
MAIN_NAMES = {MANUAL: "MANUAL", ALTCTL: "ALTCTL", POSCTL: "POSCTL", AUTO: "AUTO", ACRO: "ACRO",
              OFFBOARD: "OFFBOARD", STABILIZED: "STABILIZED"}  # fmt: skip
SUB_NAMES = {
    READY: "READY",
    TAKEOFF: "TAKEOFF",
    LOITER: "LOITER",
    MISSION: "MISSION",
    RTL: "RTL",
    LAND: "LAND",
}
MANUAL_MODES = (MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED)
FW_VERSION = (1 << 24) | (15 << 16) | (2 << 8) | 255  # v1.15.2 official
#: flight_custom_version is the git hash as a little-endian 64-bit number (px4_firmware_version_binary):
#: clients print it back as the hash, and MAVSDK reads its first three bytes as a "vendor version".
GIT_HASH = 0x5D4C3B2A1F9E8D7C
GIT_HASH_BYTES = list(struct.pack("<Q", GIT_HASH))
#: The land detector confirms a touchdown this long after it; calibrated so that a LAND from 5 m
#: ends in the automatic disarm about 16 s after the command, as measured on v1.15 SITL (SIH).
LAND_DETECT_S = 6.5
#: A COMMAND_INT whose x and y both hold this is a NaN sent as an integer: PX4 answers DENIED.
NAN_AS_INT = 0x7FF80000
#: The delay phase of PX4's braking distance, ``accel_delay_max / jerk`` with accel_delay_max
#: = 0.6 MPC_JERK_AUTO (navigator's calculate_breaking_stop): seconds at the initial speed.
BRAKE_DELAY_S = 0.6
#: How often the health and arming checks are looked at for a change to report (sim seconds).
HEALTH_CHECK_PERIOD_S = 0.25
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)


class Px4(Personality):
    AUTOPILOT = M.MAV_AUTOPILOT_PX4
    NAME = "px4"
    # Streams on by default, like the onboard link profile (rates trimmed so 100 vehicles fit a core).
    STREAMS = {
        M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
        M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
        M.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
        M.MAVLINK_MSG_ID_ATTITUDE: 10.0,
        M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
        M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
        M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    }
    READY_S = 35.0
    PARAMS = PX4_PARAMS
    PARAM_BYTEWISE = True
    ANSWERS = Px4Answers
    MISSION_SUPPORT = Px4Mission

    def configure_vehicle(self) -> None:
        p, v = self.params, self.v
        k = v.kin
        k.max_speed = p["MPC_XY_VEL_MAX"]
        k.accel_xy = p["MPC_ACC_HOR"]
        k.max_up, k.max_down = p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"]
        k.yaw_rate_max = math.radians(p["MPC_YAWRAUTO_MAX"])
        v.cruise_speed = p["MPC_XY_CRUISE"]
        v.takeoff_speed = p["MPC_TKO_SPEED"]
        v.land_speed_fast, v.land_speed_slow = p["MPC_Z_VEL_MAX_DN"], p["MPC_LAND_SPEED"]
        v.land_slow_alt = p["MPC_LAND_ALT2"]
        v.land_detect_s = LAND_DETECT_S

    def on_param_set(self, name: str) -> None:
        self.configure_vehicle()

    def boot(self) -> None:
        super().boot()
        self.main, self.sub = AUTO, LOITER
        self.setpoint: tuple[str, Any] | None = None
        #: Altitude (AMSL) a takeoff accepted while disarmed climbs to at the next arm.
        self.takeoff_alt: float | None = None
        if not hasattr(self, "events"):
            self.events = EventSender(self.v)
            self.health = HealthReport(self.events, lambda t: self.text(M.MAV_SEVERITY_CRITICAL, t))
        self.health.reset()
        self.next_health_check = self.v.now

    # --- identity -----------------------------------------------------------------------------
    def heartbeat_fields(self) -> tuple[int, int, int]:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if self.main in MANUAL_MODES:
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            if self.main not in (MANUAL, ACRO):
                base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.main == POSCTL:
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        else:
            base |= (
                M.MAV_MODE_FLAG_AUTO_ENABLED
                | M.MAV_MODE_FLAG_STABILIZE_ENABLED
                | M.MAV_MODE_FLAG_GUIDED_ENABLED
            )
        custom = (self.main << 16) | ((self.sub if self.main == AUTO else 0) << 24)
        status = M.MAV_STATE_ACTIVE if self.v.armed else M.MAV_STATE_STANDBY
        return custom, base, status

    def mode_name(self) -> str:
        if self.main == AUTO:
            return f"AUTO.{SUB_NAMES.get(self.sub, self.sub)}"
        return MAIN_NAMES.get(self.main, str(self.main))

    def send_autopilot_version(self) -> None:
        self.v.mav.autopilot_version_send(
            CAPABILITIES,
            FW_VERSION,
            FW_VERSION,
            0,
            0,
            GIT_HASH_BYTES,
            GIT_HASH_BYTES,
            [0] * 8,
            0x26AC,
            0x11,
            self.v.sysid,
        )

    def arm_refusals(self) -> list[str]:
        checks = self.failing_checks()
        return [e.message for e in check_events(checks)] or [c for c in checks if c not in CHECK_EVENTS]

    def brake_hold(self) -> None:
        """Stop where PX4's jerk-limited braking ends (at MPC_ACC_HOR), keeping the heading."""
        self.v.start_hold(self.params["MPC_ACC_HOR"], BRAKE_DELAY_S)

    # --- modes --------------------------------------------------------------------------------
    def _set_mode(self, main: int, sub: int = 0) -> int:
        """Apply a mode transition as Commander would; returns the MAV_RESULT."""
        v = self.v
        if v.rc_active and main not in MANUAL_MODES:
            return TEMPORARILY_REJECTED  # the pilot holds the sticks
        if main in MANUAL_MODES and not v.rc_active:
            self.text(M.MAV_SEVERITY_CRITICAL, "Switching mode denied: no manual control input")
            return TEMPORARILY_REJECTED
        # Commander offers offboard only while its control signal is not lost, by the same
        # COM_OF_LOSS_T that makes it leave offboard (PX4 v1.14 offboard_control_signal_lost).
        if main == OFFBOARD and v.now - v.last_setpoint_at > self.params["COM_OF_LOSS_T"]:
            self.text(M.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not possible")
            return TEMPORARILY_REJECTED
        if main == AUTO and sub == MISSION:
            return self._enter_mission()
        if main == AUTO and sub not in (TAKEOFF, LOITER, RTL, LAND):
            self.text(M.MAV_SEVERITY_CRITICAL, "Unsupported auto mode")
            return TEMPORARILY_REJECTED
        if main == AUTO and sub == TAKEOFF:
            return self._takeoff(v.home_alt + self.params["MIS_TAKEOFF_ALT"])
        if main == AUTO and sub == LOITER and self.main == AUTO and self.sub == LOITER:
            return ACCEPTED  # already there: a reposition under way keeps flying
        self.main, self.sub = main, sub if main == AUTO else 0
        if main == AUTO and sub == LAND:
            if not v.landed:
                v.start_land()
        elif main == AUTO and sub == RTL:
            self._start_rtl()
        elif main == OFFBOARD:
            self._apply_setpoint()
        elif not v.landed:
            self.brake_hold()
        return ACCEPTED

    def _enter_mission(self) -> int:
        if not self.mission.has_mission():
            self.text(M.MAV_SEVERITY_CRITICAL, "Switching to Mission is currently not possible")
            return TEMPORARILY_REJECTED
        self.main, self.sub = AUTO, MISSION
        self.mission.enter()
        return ACCEPTED

    def in_mission(self) -> bool:
        return self.main == AUTO and self.sub == MISSION

    def mission_return(self) -> None:
        """A mission's return item: AUTO.RTL, as NAV_RETURN_TO_LAUNCH."""
        self.main, self.sub = AUTO, RTL
        self.text(M.MAV_SEVERITY_INFO, "Returning to launch")
        self._start_rtl()

    def _mission_start(self, p: tuple) -> int:
        """MISSION_START: AUTO.MISSION and arm, with a mission and a valid first item."""
        count = self.mission.protocol.count(0)
        if not self.mission.has_mission():
            self.text(M.MAV_SEVERITY_CRITICAL, "Mission start denied! No valid mission")
            return M.MAV_RESULT_DENIED
        if not (finite(p[0]) and -1 <= p[0] < count):
            return M.MAV_RESULT_DENIED
        if self._set_mode(AUTO, MISSION) != ACCEPTED or self._arm_disarm((1.0, 0.0)) != ACCEPTED:
            self.text(M.MAV_SEVERITY_CRITICAL, "Mission start denied")
            return TEMPORARILY_REJECTED
        return ACCEPTED

    def _takeoff(self, alt_amsl: float) -> int:
        """AUTO.TAKEOFF to ``alt_amsl``: climbs now when armed, at the next arm when disarmed."""
        v = self.v
        if not self.has_position():
            return TEMPORARILY_REJECTED  # the mode needs a position estimate
        self.main, self.sub = AUTO, TAKEOFF
        if not v.armed:
            self.takeoff_alt = alt_amsl
        elif v.landed or v.alt_amsl < alt_amsl:
            v.start_takeoff(alt_amsl)
        return ACCEPTED

    def _start_rtl(self) -> None:
        v = self.v
        if v.landed:
            return
        # PX4 (as observed on SITL) never returns lower than 10 m above home, whatever RTL_RETURN_ALT says.
        v.start_rtl(v.home_alt + max(self.params["RTL_RETURN_ALT"], 10.0))

    # --- commands -----------------------------------------------------------------------------
    def handle_command(self, cmd: Command, src: tuple[int, int]) -> int | None:
        c, p, v = cmd.command, cmd.p, self.v
        if c == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p)
        if c == M.MAV_CMD_NAV_TAKEOFF:
            if v.rc_active:
                return TEMPORARILY_REJECTED
            alt = p[6] if finite(p[6]) else v.home_alt + self.params["MIS_TAKEOFF_ALT"]
            if cmd.is_int and cmd.frame in (
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ):
                alt = v.home_alt + p[6] if finite(p[6]) else alt
            return self._takeoff(alt)
        if c == M.MAV_CMD_NAV_LAND:
            if v.rc_active:
                return TEMPORARILY_REJECTED
            self.main, self.sub = AUTO, LAND
            self.text(M.MAV_SEVERITY_INFO, "Landing at current position")
            if not v.landed:
                v.start_land()
            return ACCEPTED
        if c == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if v.rc_active:
                return TEMPORARILY_REJECTED
            self.mission_return()
            return ACCEPTED
        if c == M.MAV_CMD_MISSION_START:
            return self._mission_start(p)
        if c == M.MAV_CMD_DO_REPOSITION:
            return self._reposition(cmd)
        if c == M.MAV_CMD_DO_CHANGE_SPEED:
            if finite(p[1]) and p[1] > 0:
                v.cruise_speed = min(p[1], v.kin.max_speed)
                if v.task in ("goto", "rtl"):
                    v.kin.h_speed = v.cruise_speed
            return ACCEPTED
        if c == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return UNSUPPORTED
            return self._set_mode(int(p[1]), int(p[2]))
        if c == M.MAV_CMD_RUN_PREARM_CHECKS:
            self.health.update(self.failing_checks(), v.now, force=True)
            return ACCEPTED
        # CONDITION_YAW and everything else: Commander has no handler.
        return UNSUPPORTED

    def _arm_disarm(self, p: tuple) -> int:
        v = self.v
        forced = round(p[1]) == 21196 if finite(p[1]) else False
        if round(p[0]) == 1:
            if v.armed:
                return ACCEPTED
            if not forced and self.failing_checks():
                # v1.15 says this only as an EVENT; the checks' own events were sent when they
                # changed (or are sent again on MAV_CMD_RUN_PREARM_CHECKS).
                self.events.send("commander_arm_denied_resolve_failures", libevents.LEVEL_CRITICAL)
                return TEMPORARILY_REJECTED
            v.arm()
            self.text(M.MAV_SEVERITY_INFO, "Armed by external command")
            if self.main == AUTO and self.sub == TAKEOFF and self.takeoff_alt is not None:
                v.start_takeoff(self.takeoff_alt)  # a takeoff accepted while disarmed climbs now
            self.takeoff_alt = None
            return ACCEPTED
        if round(p[0]) == 0:
            if not v.armed:
                return ACCEPTED
            if not v.landed and not forced:
                self.text(M.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
                return TEMPORARILY_REJECTED
            v.disarm()
            self.text(M.MAV_SEVERITY_INFO, "Disarmed by external command")
            return ACCEPTED
        return UNSUPPORTED

    def _reposition(self, cmd: Command) -> int:
        """The navigator's DO_REPOSITION: a position, a yaw-or-altitude change around the current
        setpoint, or (all three coordinates NaN) a pause at the braking point."""
        v, p = self.v, cmd.p
        if cmd.raw_xy == (NAN_AS_INT, NAN_AS_INT):
            return M.MAV_RESULT_DENIED
        flags = int(p[1]) if finite(p[1]) else 0
        if not flags & 1 or flags & ~1:
            return UNSUPPORTED
        if v.rc_active:
            return TEMPORARILY_REJECTED
        self.main, self.sub = AUTO, LOITER
        if not v.armed or v.landed:
            return ACCEPTED  # mode switched; the navigator only repositions an armed, flying vehicle
        yaw = p[3] if finite(p[3]) else None
        alt = p[6] if finite(p[6]) else v.alt_amsl
        if cmd.is_int and cmd.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt = v.home_alt + p[6] if finite(p[6]) else v.alt_amsl
        speed = p[0] if finite(p[0]) and p[0] > 0 else None
        if speed is not None:
            v.cruise_speed = min(speed, v.kin.max_speed)
        if finite(p[4]) and finite(p[5]):
            v.start_goto(p[4], p[5], alt, speed, yaw)
        elif finite(p[6]) or yaw is not None:
            # Position unchanged: keep the current setpoint (a running reposition keeps its target).
            k = v.kin
            n, e = (k.t_n, k.t_e) if v.task in ("goto", "hold", "takeoff") else (k.n, k.e)
            v.goto_local(n, e, alt, speed, yaw if yaw is not None else k.yaw)
        elif v.task == "takeoff":
            v.start_hold()
        else:
            self.brake_hold()
        return ACCEPTED

    # --- setpoints ----------------------------------------------------------------------------
    def handle_other(self, msg) -> None:
        mtype = msg.get_type()
        if mtype == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.target_system not in (0, self.v.sysid):
                return
            self.setpoint = ("local", msg)
            self.v.last_setpoint_at = self.v.now
            if self.main == OFFBOARD:
                self._apply_setpoint()
        elif mtype == "SET_ATTITUDE_TARGET":
            if msg.target_system not in (0, self.v.sysid):
                return
            self.setpoint = ("attitude", msg)
            self.v.last_setpoint_at = self.v.now
            if self.main == OFFBOARD:
                self._apply_setpoint()
        elif mtype == "SET_MODE" and msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._set_mode((msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF)

    def _apply_setpoint(self) -> None:
        if self.setpoint is None:
            return
        kind, msg = self.setpoint
        if kind == "local":
            apply_local_ned(self.v, msg, timeout_s=math.inf)
        else:
            apply_attitude(self.v, msg)

    # --- timers -------------------------------------------------------------------------------
    def tick(self) -> None:
        v = self.v
        p = self.params
        self.update_origin()
        if v.now >= self.next_health_check:
            self.next_health_check = v.now + HEALTH_CHECK_PERIOD_S
            self.health.update(self.failing_checks(), v.now)
        self.mission.tick(self.in_mission())
        self.answers.tick()
        if v.armed and v.landed:
            if not v.ever_airborne and v.now - v.armed_at > p["COM_DISARM_PRFLT"] > 0:
                v.disarm()
                self.text(M.MAV_SEVERITY_INFO, "Disarmed by auto preflight disarming")
            elif v.ever_airborne and v.now - v.landed_at - v.land_detect_s > p["COM_DISARM_LAND"] > 0:
                v.disarm()
                self.text(M.MAV_SEVERITY_INFO, "Disarmed by landing")
        if self.main == OFFBOARD and v.now - v.last_setpoint_at > p["COM_OF_LOSS_T"]:
            self.main, self.sub = AUTO, LOITER
            if not v.landed:
                self.brake_hold()
            self.text(M.MAV_SEVERITY_CRITICAL, "Failsafe: offboard control lost, switching to Hold")

    def on_takeoff_done(self) -> None:
        if self.main == AUTO and self.sub == TAKEOFF:
            self.sub = LOITER

    def rc_takeover(self, active: bool) -> None:
        v = self.v
        if active:
            self.main, self.sub = POSCTL, 0
            if not v.landed:
                v.start_hold()
            self.text(M.MAV_SEVERITY_INFO, "Pilot took over using sticks: Position mode")
        elif self.main in MANUAL_MODES:
            self.main, self.sub = AUTO, LOITER
            if not v.landed:
                v.start_hold()
            self.text(M.MAV_SEVERITY_WARNING, "Manual control lost, switching to Hold")
