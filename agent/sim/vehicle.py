"""A simulated vehicle's true state and its flight tasks, independent of the autopilot personality.

The personality (``personalities/px4.py``, ``ardupilot.py``) decides what a MAVLink command means and
which task to run; this module flies the task: takeoff, hold, goto, land, return to launch, velocity
and attitude setpoints. It reports milestones (takeoff complete, touchdown) back to the personality,
which applies the firmware's reaction (mode change, auto-disarm). Faults only flip flags here.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim.battery import Battery
from agent.sim.config import VehicleConfig
from agent.sim.geo import LocalFrame
from agent.sim.physics import (
    H_POSITION,
    H_VELOCITY,
    V_POSITION,
    V_VELOCITY,
    YAW_ANGLE,
    YAW_RATE,
    YAW_TRAVEL,
    YAW_TURN,
    Kinematics,
)

if TYPE_CHECKING:
    from agent.sim.personalities.base import Personality

TASK_IDLE = "idle"
TASK_TAKEOFF = "takeoff"
TASK_HOLD = "hold"
TASK_GOTO = "goto"
TASK_LAND = "land"
TASK_RTL = "rtl"
TASK_VELOCITY = "velocity"

RTL_CLIMB, RTL_RETURN, RTL_LOITER, RTL_LAND = "climb", "return", "loiter", "land"


class _Writer:
    """File-like sink for pymavlink: every packed message goes to the vehicle's links."""

    __slots__ = ("sink",)

    def __init__(self) -> None:
        self.sink: Callable[[bytes], None] = lambda _b: None

    def write(self, buf: bytes) -> None:
        self.sink(buf)


class Vehicle:
    """True simulated state. Times are simulated seconds since the simulator started."""

    def __init__(self, index: int, cfg: VehicleConfig, sysid: int, seed: int):
        self.index = index
        self.cfg = cfg
        self.sysid = sysid
        self.frame = LocalFrame(cfg.lat, cfg.lon, cfg.alt)
        self.rng = random.Random(seed * 100003 + index)
        self.kin = Kinematics()
        self.battery = Battery(cfg.battery)
        self.writer = _Writer()
        self.mav = mavlink.MAVLink(self.writer, srcSystem=sysid, srcComponent=1)
        self.now = 0.0
        self.boot_time = 0.0
        self.armed = False
        self.armed_at = 0.0
        self.landed_at = 0.0
        self.ever_airborne = False
        self.home_n = self.home_e = 0.0
        self.home_alt = cfg.alt
        self.task = TASK_IDLE
        #: Sim time and position (lat, lon) where the last hold began: a test measures a stop
        #: from there, whatever the wall-clock delay of the command that asked for it.
        self.hold_since: dict[str, float] | None = None
        self.rtl_phase = RTL_CLIMB
        self.rtl_alt = cfg.alt
        #: RTL: keep the heading on the way home (else face home); seconds over home before landing.
        self.rtl_keep_heading = False
        self.rtl_loiter_s = 0.0
        self.rtl_loiter_until = 0.0
        #: A takeoff's motors spool up until this sim time before the climb starts.
        self.takeoff_climb_at = 0.0
        #: Sim time the vehicle last left the ground since it was armed (-inf: not yet).
        self.takeoff_at = -math.inf
        #: Flights since the simulator started (FLIGHT_INFORMATION's flight id).
        self.flights = 0
        #: The firmware's land detector confirms a touchdown this long after it (EXTENDED_SYS_STATE
        #: keeps reporting LANDING meanwhile).
        self.land_detect_s = 0.0
        self.task_alt = cfg.alt
        self.velocity_until = math.inf
        self.cruise_speed = 5.0
        self.takeoff_speed = 1.5
        self.land_speed_fast = 1.0
        self.land_speed_slow = 0.7
        self.land_slow_alt = 5.0
        self.satellites = 10 + self.rng.randint(0, 4)
        # Faults: each is "active until" a sim time (inf: until cleared).
        self.gps_lost_until = -1.0
        self.link_down_until = -1.0
        self.rc_until = -1.0
        self.health_failed: dict[str, float] = {}
        self.set_wind(cfg.wind_speed_mps, cfg.wind_direction_deg)
        self._personality: Personality | None = None  # set by personalities.create()
        #: Reboot the flight controller (the link drops, it boots again); set by the server.
        self.request_reboot: Callable[[], None] = lambda: None
        self.last_setpoint_at = -math.inf

    @property
    def personality(self) -> Personality:
        """The autopilot personality, which decides what MAVLink means for this vehicle; the
        physics steps without one (tests of the building blocks), nothing that speaks MAVLink."""
        if self._personality is None:
            raise RuntimeError("the vehicle has no personality yet: personalities.create() sets it")
        return self._personality

    @personality.setter
    def personality(self, personality: Personality) -> None:
        self._personality = personality

    # --- derived state ------------------------------------------------------------------------
    @property
    def alt_amsl(self) -> float:
        return self.frame.alt0 - self.kin.d

    @property
    def relative_alt(self) -> float:
        return self.alt_amsl - self.home_alt

    def position(self) -> tuple[float, float]:
        return self.frame.to_global(self.kin.n, self.kin.e)

    def home_position(self) -> tuple[float, float]:
        return self.frame.to_global(self.home_n, self.home_e)

    @property
    def time_boot_ms(self) -> int:
        return int((self.now - self.boot_time) * 1000.0) & 0xFFFFFFFF

    @property
    def landed(self) -> bool:
        return self.kin.on_ground

    def landed_state(self) -> int:
        if self.kin.on_ground:
            if self.armed and self.ever_airborne and self.now - self.landed_at < self.land_detect_s:
                return mavlink.MAV_LANDED_STATE_LANDING
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.task == TASK_TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.task == TASK_LAND or (self.task == TASK_RTL and self.rtl_phase == RTL_LAND):
            return (
                mavlink.MAV_LANDED_STATE_IN_AIR
                if self.relative_alt > 20
                else mavlink.MAV_LANDED_STATE_LANDING
            )
        return mavlink.MAV_LANDED_STATE_IN_AIR

    @property
    def gps_ok(self) -> bool:
        return self.gps_lost_until < self.now

    @property
    def link_up(self) -> bool:
        return self.link_down_until < self.now

    @property
    def rc_active(self) -> bool:
        return self.rc_until >= self.now

    def failed_checks(self) -> list[str]:
        out = [name for name, until in self.health_failed.items() if until >= self.now]
        if not self.gps_ok and "gps" not in out:
            out.append("gps")
        return out

    def heading_deg(self) -> float:
        return math.degrees(self.kin.yaw) % 360.0

    def attitude(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw in radians: a lean proportional to the air-relative speed, enough for a
        believable horizon."""
        k = self.kin
        c, s = math.cos(k.yaw), math.sin(k.yaw)
        fwd = k.air_n * c + k.air_e * s
        right = -k.air_n * s + k.air_e * c
        return 0.03 * right, -0.03 * fwd, math.atan2(s, c)

    def set_wind(self, speed_mps: float, direction_deg: float) -> None:
        """``direction_deg`` is where the wind blows from (meteorological convention)."""
        to = math.radians(direction_deg + 180.0)
        self.kin.wind_n = speed_mps * math.cos(to)
        self.kin.wind_e = speed_mps * math.sin(to)
        self.wind_speed = speed_mps
        self.wind_direction = direction_deg

    # --- arming -------------------------------------------------------------------------------
    def arm(self) -> None:
        self.armed = True
        self.armed_at = self.now
        self.ever_airborne = False
        self.takeoff_at = -math.inf
        # Home is set at arming, where the vehicle stands.
        self.home_n, self.home_e, self.home_alt = self.kin.n, self.kin.e, self.alt_amsl
        self.kin.hold_here()
        self.task = TASK_IDLE

    def disarm(self) -> None:
        self.armed = False
        self.task = TASK_IDLE
        self.kin.hold_here()
        if self.kin.on_ground:
            self.battery.landed_and_disarmed()

    # --- flight tasks -------------------------------------------------------------------------
    def _target_d(self, alt_amsl: float) -> float:
        return min(0.0, self.frame.alt0 - alt_amsl)

    def start_takeoff(self, alt_amsl: float, spool_s: float = 0.0, climb_mps: float | None = None) -> None:
        """Climb to ``alt_amsl`` at ``climb_mps`` (default: the takeoff speed) after the motors
        spooled up for ``spool_s`` on the ground."""
        k = self.kin
        k.hold_here()
        self.task = TASK_TAKEOFF
        self.task_alt = alt_amsl
        self.takeoff_climb_at = self.now + spool_s
        k.t_d = self._target_d(alt_amsl)
        k.v_up_limit = climb_mps or self.takeoff_speed

    def start_hold(self, brake_accel: float | None = None, brake_delay_s: float = 0.0) -> None:
        """Stop where braking ends and hold (see :meth:`Kinematics.hold_here`), keeping the heading."""
        self.task = TASK_HOLD
        lat, lon = self.position()
        self.hold_since = {"sim_time_s": self.now, "lat": lat, "lon": lon}
        self.kin.hold_here(brake_accel, brake_delay_s)

    def start_goto(
        self, lat: float, lon: float, alt_amsl: float, speed: float | None, yaw: float | None
    ) -> None:
        n, e = self.frame.to_local(lat, lon)
        self.goto_local(n, e, alt_amsl, speed, yaw)

    def goto_local(self, n: float, e: float, alt_amsl: float, speed: float | None, yaw: float | None) -> None:
        k = self.kin
        self.task = TASK_GOTO
        k.h_mode, k.v_mode = H_POSITION, V_POSITION
        k.h_accel = k.accel_xy
        k.t_n, k.t_e = n, e
        k.t_d = self._target_d(alt_amsl)
        k.h_speed = min(speed if speed and speed > 0 else self.cruise_speed, k.max_speed)
        k.v_up_limit, k.v_down_limit = k.max_up, k.max_down
        if yaw is None:
            k.yaw_mode = YAW_TRAVEL
        else:
            k.yaw_mode, k.t_yaw = YAW_ANGLE, yaw

    def set_yaw(self, yaw: float) -> None:
        """Turn to an absolute heading (radians) the shortest way, as both firmwares do."""
        self.kin.yaw_mode = YAW_ANGLE
        self.kin.t_yaw = yaw % (2 * math.pi)

    def turn_by(self, offset: float) -> None:
        """Rotate by ``offset`` radians in its direction (clockwise positive), whatever its size."""
        self.kin.yaw_mode = YAW_TURN
        self.kin.t_yaw_left = offset

    def start_land(self) -> None:
        k = self.kin
        self.task = TASK_LAND
        k.h_mode, k.v_mode = H_POSITION, V_VELOCITY
        k.h_accel = k.accel_xy
        k.t_n, k.t_e = k.n, k.e
        k.yaw_mode, k.t_yaw = YAW_ANGLE, k.yaw

    def start_rtl(self, return_alt_amsl: float, keep_heading: bool = False, loiter_s: float = 0.0) -> None:
        """Climb to ``return_alt_amsl`` (never down), fly home (facing it, or ``keep_heading``),
        wait ``loiter_s`` over home, then land."""
        k = self.kin
        self.task = TASK_RTL
        self.rtl_alt = max(return_alt_amsl, self.alt_amsl)
        self.rtl_phase = RTL_CLIMB
        self.rtl_keep_heading, self.rtl_loiter_s = keep_heading, loiter_s
        k.hold_here()
        k.t_d = self._target_d(self.rtl_alt)

    def set_velocity(  # noqa: PLR0917 - mirrors a setpoint message's fields
        self, vn: float, ve: float, vd: float, yaw: float | None, yaw_rate: float | None, timeout_s: float
    ) -> None:
        k = self.kin
        self.task = TASK_VELOCITY
        k.h_mode, k.v_mode = H_VELOCITY, V_VELOCITY
        k.h_accel = k.accel_xy
        k.t_vn, k.t_ve, k.t_vd = vn, ve, vd
        k.v_up_limit, k.v_down_limit = k.max_up, k.max_down
        if yaw_rate is not None:
            k.yaw_mode, k.t_yaw_rate = YAW_RATE, yaw_rate
        elif yaw is not None:
            k.yaw_mode, k.t_yaw = YAW_ANGLE, yaw
        else:
            k.yaw_mode, k.t_yaw = YAW_ANGLE, k.yaw
        self.velocity_until = self.now + timeout_s

    def set_attitude(
        self, roll: float, pitch: float, yaw: float | None, yaw_rate: float | None, thrust: float
    ):
        """Tilt maps to a body velocity (35 degrees = full speed), thrust 0.5 to hover."""
        k = self.kin
        full = math.radians(35.0)
        fwd = -max(-1.0, min(1.0, pitch / full)) * k.max_speed
        right = max(-1.0, min(1.0, roll / full)) * k.max_speed
        c, s = math.cos(k.yaw), math.sin(k.yaw)
        vd = -(thrust - 0.5) * 2.0 * (k.max_up if thrust > 0.5 else k.max_down)
        self.set_velocity(fwd * c - right * s, fwd * s + right * c, vd, yaw, yaw_rate, math.inf)

    # --- per step -----------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        self.now += dt
        k = self.kin
        if self.task == TASK_LAND or (self.task == TASK_RTL and self.rtl_phase == RTL_LAND):
            fast = self.relative_alt > self.land_slow_alt
            k.t_vd = self.land_speed_fast if fast else self.land_speed_slow
            k.v_down_limit = max(k.t_vd, 0.1)
        elif self.task == TASK_VELOCITY and self.now >= self.velocity_until:
            self.start_hold()
        elif self.task == TASK_TAKEOFF and k.on_ground:
            # The motors spool up on the ground before the climb starts.
            k.t_d = k.d if self.now < self.takeoff_climb_at else self._target_d(self.task_alt)
        was_airborne = not k.on_ground
        before = k.distance_m
        touched = k.step(dt, self.armed)
        if not k.on_ground and not self.ever_airborne:
            self.ever_airborne = True
            self.takeoff_at = self.now
            self.flights += 1
        self.battery.step(dt, self.armed, k.distance_m - before)
        if touched and was_airborne:
            self.landed_at = self.now
            if self.task in (TASK_LAND, TASK_RTL, TASK_TAKEOFF):
                self.task = TASK_IDLE
            k.hold_here()
            if self._personality is not None:
                self._personality.on_touchdown()
            return
        if self.task == TASK_TAKEOFF and self.alt_amsl >= self.task_alt - 0.1:
            self.task = TASK_HOLD
            if self._personality is not None:
                self._personality.on_takeoff_done()
        elif self.task == TASK_RTL:
            self._rtl_step()

    def _rtl_step(self) -> None:
        k = self.kin
        if self.rtl_phase == RTL_CLIMB and self.alt_amsl >= self.rtl_alt - 0.3:
            self.rtl_phase = RTL_RETURN
            yaw = k.yaw if self.rtl_keep_heading else None
            self.goto_local(self.home_n, self.home_e, self.rtl_alt, self.cruise_speed, yaw)
            self.task = TASK_RTL
        elif (
            self.rtl_phase == RTL_RETURN
            and math.hypot(self.home_n - k.n, self.home_e - k.e) < 0.3
            and k.ground_speed() < 0.3
        ):
            self.rtl_phase = RTL_LOITER
            self.rtl_loiter_until = self.now + self.rtl_loiter_s
        elif self.rtl_phase == RTL_LOITER and self.now >= self.rtl_loiter_until:
            self.rtl_phase = RTL_LAND
            k.h_mode, k.v_mode = H_POSITION, V_VELOCITY
            k.t_n, k.t_e = self.home_n, self.home_e
            k.yaw_mode, k.t_yaw = YAW_ANGLE, k.yaw

    def reset_after_reboot(self) -> None:
        """A flight controller reboot: on the ground where it was, disarmed, a new boot time, and
        a new estimator origin and home where it stands (the local frame is measured from there)."""
        k = self.kin
        lat, lon = self.position()
        self.frame = LocalFrame(lat, lon, self.frame.alt0)
        k.n = k.e = k.d = 0.0
        self.home_n = self.home_e = 0.0
        self.home_alt = self.frame.alt0
        k.vn = k.ve = k.vd = k.air_n = k.air_e = 0.0
        k.on_ground = True
        k.hold_here()
        self.armed = False
        self.task = TASK_IDLE
        self.boot_time = self.now
        self.battery.landed_and_disarmed()
