"""ArduCopter as observed on a real 4.7-dev SITL.

Streams are off until asked for (SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM); the vehicle boots in
STABILIZE; arming failures answer FAILED with the reasons only in STATUSTEXT, one per failing check,
all in the same instant; arming is refused for ``ready_after_s`` after boot ("Arm: System not
initialised", then "PreArm: Need Position Estimate" in modes that need a position) and
GLOBAL_POSITION_INT carries zeros until the EKF has its origin, which it then announces with
GPS_GLOBAL_ORIGIN and HOME_POSITION. NAV_TAKEOFF only when armed, in GUIDED and landed;
SET_POSITION_TARGET_* are silently ignored outside GUIDED, and one without a yaw makes the vehicle
face where it goes (stopping on a target at the current spot overshoots and turns back to it).
BRAKE stops at once (BRAKE_MODE_DECEL_RATE) keeping the heading. CONDITION_YAW turns the shortest
way to an absolute angle with direction 0, the given way with direction ±1, and by any offset up
to 360° when relative.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.message_answers import ArduPilotAnswers
from agent.sim.params import ARDUPILOT_PARAMS
from agent.sim.personalities.ardupilot_mission import ArduPilotMission
from agent.sim.personalities.ardupilot_streams import DATA_STREAMS
from agent.sim.personalities.base import (
    ACCEPTED,
    DENIED,
    FAILED,
    UNSUPPORTED,
    Command,
    Personality,
    finite,
)
from agent.sim.personalities.setpoints import (
    POS_IGNORE,
    VEL_IGNORE,
    YAW_IGNORE,
    apply_attitude,
    apply_local_ned,
)
from agent.sim.physics import wrap_pi

M = mavlink

MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE",
    18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW",
    24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}  # fmt: skip
STABILIZE, AUTO, GUIDED, LOITER, RTL, LAND = 0, 3, 4, 5, 6, 9
BRAKE = 17
GUIDED_FLAG_MODES = {3, 4, 5, 6, 7, 16, 17, 19, 21, 23, 27}
NEEDS_POSITION = {3, 5, 6, 7, 16, 17, 21, 23, 27}
NOT_ARMABLE = {3, 6, 7, 9, 21, 27}
#: Guided velocity/attitude setpoints stop after this long without a new one (GUID_TIMEOUT).
GUIDED_TIMEOUT_S = 3.0
#: LAND mode disarms this long after touchdown ("SIM Hit ground" then "Disarming motors").
LAND_DISARM_S = 2.0
#: BRAKE mode's horizontal deceleration (Copter's BRAKE_MODE_DECEL_RATE, 750 cm/s²).
BRAKE_DECEL_MPS2 = 7.5
#: A takeoff as measured on SITL 4.7 with default parameters: 0.5 m of height about 4 s after the
#: NAV_TAKEOFF ACK (motor spool-up and the takeoff controller: this long on the ground, then the
#: climb's first half metre), then about 1.2 m/s.
TAKEOFF_SPOOL_S = 3.45
TAKEOFF_CLIMB_MPS = 1.2
#: The unsolicited PARAM_VALUEs right after boot (21 in 3 s observed).
PARAM_BURST = 21
#: Arm-check texts of the simulator's health checks.
CHECK_TEXTS = {
    "gps": "PreArm: Need 3D Fix",
    "accel": "PreArm: Accels not healthy",
    "gyro": "PreArm: Gyros not healthy",
    "mag": "PreArm: Compass not healthy",
    "baro": "PreArm: Baro not healthy",
    "battery": "PreArm: Battery 1 unhealthy",
    "rc": "PreArm: RC not found",
    "ekf": "PreArm: AHRS: EKF3 not started",
    "motors": "PreArm: Motors: check failed",
}
FW_VERSION = (4 << 24) | (7 << 16) | (0 << 8) | M.FIRMWARE_VERSION_TYPE_DEV
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
)


class ArduPilot(Personality):
    AUTOPILOT = M.MAV_AUTOPILOT_ARDUPILOTMEGA
    NAME = "ardupilot"
    #: Copter's SRn_* defaults are all 0: only the heartbeat is unsolicited.
    STREAMS = {M.MAVLINK_MSG_ID_HEARTBEAT: 1.0}
    PARAMS = ARDUPILOT_PARAMS
    ANSWERS = ArduPilotAnswers
    MISSION_SUPPORT = ArduPilotMission
    mission: ArduPilotMission
    RC_ALWAYS = True
    READY_S = 40.0
    ZERO_POSITION_WITHOUT_ESTIMATE = True

    def configure_vehicle(self) -> None:
        p, v = self.params, self.v
        k = v.kin
        self.params["SYSID_THISMAV"] = float(v.sysid)
        k.max_speed = max(p["WPNAV_SPEED"] / 100.0, 12.0)
        k.accel_xy = p["WPNAV_ACCEL"] / 100.0
        k.max_up, k.max_down = p["WPNAV_SPEED_UP"] / 100.0, p["WPNAV_SPEED_DN"] / 100.0
        k.yaw_rate_max = math.radians(p["ATC_SLEW_YAW"] / 100.0)
        v.cruise_speed = p["WPNAV_SPEED"] / 100.0
        v.takeoff_speed = p["PILOT_SPEED_UP"] / 100.0
        v.land_speed_fast, v.land_speed_slow = p["WPNAV_SPEED_DN"] / 100.0, p["LAND_SPEED"] / 100.0
        v.land_slow_alt = p["LAND_ALT_LOW"] / 100.0

    def on_param_set(self, name: str) -> None:
        self.configure_vehicle()

    def boot(self) -> None:
        super().boot()
        self.mode = STABILIZE
        self.guided_target: tuple[float, float, float, int] | None = None
        self.param_burst = 0
        self.land_disarm_at = math.inf
        #: ModeAuto may leave the ground (MISSION_START, or a guided takeoff since the arm).
        self.auto_armed = False

    # --- identity -----------------------------------------------------------------------------
    def heartbeat_fields(self) -> tuple[int, int, int]:
        base = (
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        )
        if self.mode in GUIDED_FLAG_MODES:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        return self.mode, base, M.MAV_STATE_ACTIVE if self.v.armed else M.MAV_STATE_STANDBY

    def mode_name(self) -> str:
        return MODES.get(self.mode, str(self.mode))

    def send_autopilot_version(self) -> None:
        self.v.mav.autopilot_version_send(
            CAPABILITIES,
            FW_VERSION,
            0,
            0,
            0,
            list(b"90700977"),
            [0] * 8,
            [0] * 8,
            0x1209,
            0x5740,
            self.v.sysid,
        )

    def arm_refusals(self) -> list[str]:
        """ "Arm: System not initialised" for the first half of the readiness delay (nothing else
        is checked then), "PreArm: Need Position Estimate" for the rest of it in modes that need a
        position, then every failing check."""
        v = self.v
        if v.now - v.boot_time < self.ready_s / 2:
            return ["Arm: System not initialised"]
        texts = []
        if self.mode in NOT_ARMABLE:
            texts.append("Arm: Mode not armable")
        needs_position = self.mode == GUIDED or self.mode in NEEDS_POSITION
        if not self.has_position() and needs_position:
            texts.append("PreArm: Need Position Estimate")
        texts += [CHECK_TEXTS[check] for check in v.failed_checks()]
        return texts

    def on_origin_set(self) -> None:
        from agent.sim.telemetry import send_gps_global_origin, send_home_position

        send_gps_global_origin(self.v)
        send_home_position(self.v)

    def send_position_target(self) -> None:
        if self.mode != GUIDED or self.guided_target is None:
            return
        lat, lon, alt, mask = self.guided_target
        self.v.mav.position_target_global_int_send(
            self.v.time_boot_ms, M.MAV_FRAME_GLOBAL, mask, round(lat * 1e7), round(lon * 1e7), alt,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        )  # fmt: skip

    # --- modes --------------------------------------------------------------------------------
    def set_mode(self, mode: int) -> bool:
        v = self.v
        if mode not in MODES:
            return False
        if v.rc_active and mode != LOITER:
            return False  # the pilot's mode switch wins
        if mode in NEEDS_POSITION and not v.gps_ok:
            self.text(M.MAV_SEVERITY_WARNING, f"Mode change to {MODES[mode]} failed: requires position")
            return False
        if mode == AUTO and not self.mission.can_enter():
            self.text(M.MAV_SEVERITY_WARNING, "Mode change to AUTO failed: init failed")
            return False
        if mode == AUTO:
            self.mission.enter()
        self.mode = mode
        self.guided_target = None
        if v.landed:
            return True
        if mode == LAND:
            v.start_land()
        elif mode == RTL:
            self.fly_rtl()
        elif mode == BRAKE:
            v.start_hold(BRAKE_DECEL_MPS2)
        else:
            v.start_hold()
        return True

    # --- commands -----------------------------------------------------------------------------
    def handle_command(self, cmd: Command, src: tuple[int, int]) -> int | None:
        c, p, v = cmd.command, cmd.p, self.v
        if c == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p)
        if c == M.MAV_CMD_NAV_TAKEOFF:
            if cmd.is_int and cmd.frame != M.MAV_FRAME_GLOBAL_RELATIVE_ALT:
                return DENIED
            alt = p[6]
            if not (v.armed and self.mode == GUIDED and v.landed and finite(alt) and alt > 0):
                return FAILED
            self.guided_target = None
            self.start_takeoff(v.home_alt + alt)
            self.auto_armed = True
            return ACCEPTED
        if c == M.MAV_CMD_NAV_LAND:
            return ACCEPTED if self.set_mode(LAND) else FAILED
        if c == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ACCEPTED if self.set_mode(RTL) else FAILED
        if c == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return FAILED
            return ACCEPTED if self.set_mode(int(p[1])) else FAILED
        if c == M.MAV_CMD_CONDITION_YAW:
            return self._condition_yaw(p)
        if c == M.MAV_CMD_DO_CHANGE_SPEED:
            if not (finite(p[1]) and p[1] > 0):
                return FAILED
            if int(p[0]) in (0, 1):
                v.cruise_speed = min(p[1], v.kin.max_speed)
                if v.task == "goto":
                    v.kin.h_speed = v.cruise_speed
            return ACCEPTED
        if c == M.MAV_CMD_DO_REPOSITION:
            return self._reposition(cmd)
        if c == M.MAV_CMD_MISSION_START:
            return self.mission.mission_start(p)
        return UNSUPPORTED

    def start_takeoff(self, alt_amsl: float) -> None:
        """Copter's takeoff: the motors spool up, then the climb (see TAKEOFF_SPOOL_S)."""
        self.v.start_takeoff(alt_amsl, TAKEOFF_SPOOL_S, TAKEOFF_CLIMB_MPS)

    def fly_rtl(self) -> None:
        """RTL: climb to RTL_ALT, fly home keeping the heading (WP_YAW_BEHAVIOR 2 does not yaw in
        RTL), loiter RTL_LOIT_TIME over home, land."""
        p = self.params
        self.v.start_rtl(
            self.v.home_alt + p["RTL_ALT"] / 100.0,
            keep_heading=p["WP_YAW_BEHAVIOR"] in (0, 2),
            loiter_s=max(p["RTL_LOIT_TIME"], 0) / 1000.0,
        )

    # --- hooks for the mission ----------------------------------------------------------------
    def in_mission(self) -> bool:
        return self.mode == AUTO

    def in_guided(self) -> bool:
        return self.mode == GUIDED

    def guided_goto(self, lat: float, lon: float, alt: float) -> bool:
        return self._fly_to(lat, lon, alt, None, 0x0DF8)

    def change_guided_alt(self, alt: float) -> bool:
        if self.guided_target is None:
            return False
        lat, lon, _alt, mask = self.guided_target
        return self._fly_to(lat, lon, alt, None, mask)

    def disarm_now(self) -> None:
        self._disarm()

    def fence_present(self) -> bool:
        return self.params["FENCE_TYPE"] != 0

    def fence_enabled(self) -> bool:
        return self.params["FENCE_ENABLE"] == 1

    def _arm_disarm(self, p: tuple) -> int:
        v = self.v
        forced = finite(p[1]) and round(p[1]) == 21196
        if round(p[0]) == 1:
            if v.armed:
                return ACCEPTED
            refusals = [] if forced else self.arm_refusals()
            for text in refusals:
                self.text(M.MAV_SEVERITY_CRITICAL, text)
            if refusals:
                return FAILED
            v.arm()
            self._announce_home()
            return ACCEPTED
        if round(p[0]) == 0:
            if not v.armed:
                return ACCEPTED
            if not v.landed and not forced:
                return FAILED
            self._disarm()
            return ACCEPTED
        return FAILED

    def _disarm(self) -> None:
        self.auto_armed = False
        self.v.disarm()
        self.land_disarm_at = math.inf
        self.text(M.MAV_SEVERITY_INFO, "Disarming motors")

    def _condition_yaw(self, p: tuple) -> int:
        """Copter's fixed yaw: a relative angle is an offset (signed by the direction) from the
        current yaw target; an absolute one goes the shortest way, or the given way (direction
        ±1) even beyond 180°."""
        angle, rate, direction, relative = p[0], p[1], p[2], p[3]
        if not (finite(angle) and 0.0 <= angle <= 360.0 and relative in (0.0, 1.0)):
            return FAILED
        v = self.v
        k = v.kin
        if finite(rate) and rate > 0:
            k.yaw_rate_max = math.radians(rate)
        else:
            k.yaw_rate_max = math.radians(self.params["ATC_SLEW_YAW"] / 100.0)
        direction = direction if finite(direction) else 0.0
        if relative == 1.0:
            v.turn_by(math.radians(angle) * (-1.0 if direction < 0 else 1.0))
            return ACCEPTED
        offset = wrap_pi(math.radians(angle) - k.yaw)
        if direction < 0 < offset:
            offset -= 2 * math.pi
        elif direction > 0 > offset:
            offset += 2 * math.pi
        v.turn_by(offset)
        return ACCEPTED

    def _reposition(self, cmd: Command) -> int:
        p, v = cmd.p, self.v
        if self.mode != GUIDED and not (finite(p[1]) and int(p[1]) & 1):
            return DENIED
        if not v.armed or v.landed:
            return FAILED
        if self.mode != GUIDED and not self.set_mode(GUIDED):
            return FAILED
        alt = p[6]
        if (
            cmd.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            or not cmd.is_int
        ):
            alt = v.home_alt + p[6]
        if not self._fly_to(p[4], p[5], alt, None, 0x0DF8):
            return FAILED
        return ACCEPTED

    # --- setpoints ----------------------------------------------------------------------------
    def handle_other(self, msg) -> None:
        mtype = msg.get_type()
        v = self.v
        if mtype == "SET_MODE":
            # Legacy SET_MODE works but gets no COMMAND_ACK in this version.
            if msg.target_system in (0, v.sysid) and msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self.set_mode(msg.custom_mode)
        elif mtype == "REQUEST_DATA_STREAM":
            if msg.target_system in (0, v.sysid):
                self._data_stream(msg.req_stream_id, msg.req_message_rate if msg.start_stop else 0)
        elif mtype in (
            "SET_POSITION_TARGET_GLOBAL_INT",
            "SET_POSITION_TARGET_LOCAL_NED",
            "SET_ATTITUDE_TARGET",
        ):
            if (
                msg.target_system not in (0, v.sysid)
                or self.mode != GUIDED
                or (v.landed and v.task != "takeoff")
            ):
                return  # silently ignored unless in GUIDED (and flying)
            v.last_setpoint_at = v.now
            if mtype == "SET_POSITION_TARGET_GLOBAL_INT":
                self._global_target(msg)
            elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
                self.guided_target = None
                if not apply_local_ned(v, msg, timeout_s=GUIDED_TIMEOUT_S):
                    v.start_hold()
            else:
                self.guided_target = None
                apply_attitude(v, msg)
                v.velocity_until = v.now + GUIDED_TIMEOUT_S

    def _global_target(self, msg) -> None:
        v = self.v
        mask = msg.type_mask
        if mask & POS_IGNORE != POS_IGNORE:
            alt = msg.alt
            if msg.coordinate_frame in (
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
            ):
                alt = v.home_alt + msg.alt
            yaw = None if mask & YAW_IGNORE or not finite(msg.yaw) else msg.yaw
            if not self._fly_to(msg.lat_int / 1e7, msg.lon_int / 1e7, alt, yaw, mask):
                v.start_hold()  # invalid input: stop and hold
        elif mask & VEL_IGNORE != VEL_IGNORE and finite(msg.vx) and finite(msg.vy) and finite(msg.vz):
            self.guided_target = None
            v.set_velocity(msg.vx, msg.vy, msg.vz, None, None, GUIDED_TIMEOUT_S)
        else:
            v.start_hold()

    def _fly_to(self, lat: float, lon: float, alt: float, yaw: float | None, mask: int) -> bool:
        if not (finite(lat) and finite(lon) and finite(alt)) or abs(lat) > 90 or abs(lon) > 180:
            self.guided_target = None
            return False
        if lat == 0.0 and lon == 0.0:
            self.guided_target = None
            return False
        self.guided_target = (lat, lon, alt, mask)
        self.v.start_goto(lat, lon, alt, None, yaw)
        return True

    def _data_stream(self, stream_id: int, rate_hz: float) -> None:
        now = self.v.now
        groups = DATA_STREAMS.keys() if stream_id == M.MAV_DATA_STREAM_ALL else (stream_id,)
        for g in groups:
            for msg_id in DATA_STREAMS.get(g, ()):
                self.streams.set_rate_hz(msg_id, rate_hz, now)

    # --- timers -------------------------------------------------------------------------------
    def _announce_home(self) -> None:
        from agent.sim.telemetry import send_home_position

        send_home_position(self.v)

    def tick(self) -> None:
        v = self.v
        burst = min(PARAM_BURST, len(self.param_store.names))
        if self.param_burst < burst and v.now - v.boot_time >= self.param_burst * 0.14:
            self._param_value(self.param_store.names[self.param_burst], self.param_burst)
            self.param_burst += 1
        self.update_origin()
        self.mission.tick(self.mode == AUTO)
        self.answers.tick()
        if (
            v.armed
            and v.landed
            and (
                v.now >= self.land_disarm_at
                or v.now - max(v.armed_at, v.landed_at) > self.params["DISARM_DELAY"] > 0
            )
        ):
            self._disarm()

    def on_touchdown(self) -> None:
        v = self.v
        self.text(M.MAV_SEVERITY_INFO, f"SIM Hit ground at {max(v.land_speed_slow, 0.1):.1f} m/s")
        self.guided_target = None
        if self.mode in (LAND, RTL, AUTO):
            self.land_disarm_at = v.now + LAND_DISARM_S

    def on_takeoff_done(self) -> None: ...

    def rc_takeover(self, active: bool) -> None:
        v = self.v
        if active:
            self.mode = LOITER
            self.guided_target = None
            if not v.landed:
                v.start_hold()
            self.text(M.MAV_SEVERITY_INFO, "RC override: LOITER")
        else:
            self.text(M.MAV_SEVERITY_INFO, "RC released")
