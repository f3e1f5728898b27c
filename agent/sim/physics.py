"""Point-mass multicopter kinematics with the limits a position controller imposes.

State is local NED metres from the vehicle's spawn point (``d`` positive down, the ground is at
``d == 0``), velocity in m/s and yaw in radians. Each step the flight task sets one horizontal, one
vertical and one yaw demand; :meth:`Kinematics.step` turns it into motion limited by speed,
acceleration, climb/descent and yaw rate. Wind is a constant drift added to the ground velocity; the
controller learns it with a lag (``WIND_TAU_S``) and leans into it, so gusts show as a transient
drift, as on a real vehicle. Pure arithmetic on floats: no allocation per step.
"""

from __future__ import annotations

import math

H_POSITION = 0
H_VELOCITY = 1
V_POSITION = 0
V_VELOCITY = 1
YAW_ANGLE = 0
YAW_RATE = 1
#: Face the direction of travel when moving, else keep the current yaw.
YAW_TRAVEL = 2
#: Rotate by ``t_yaw_left`` radians (signed, any size) in that direction, then hold the heading.
YAW_TURN = 3

#: Speed a braked vehicle may still use to correct its hold point afterwards (wind drift).
BRAKE_MIN_HOLD_SPEED = 2.0

KP_XY = 1.0
KP_Z = 1.0
KP_YAW = 2.0
WIND_TAU_S = 3.0
TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % TWO_PI - math.pi


class Kinematics:
    """One vehicle's motion. Demands are plain attributes so the flight task sets them cheaply."""

    __slots__ = (
        "accel_xy",
        "accel_z",
        "air_e",
        "air_n",
        "d",
        "distance_m",
        "e",
        "h_accel",
        "h_mode",
        "h_speed",
        "max_down",
        "max_speed",
        "max_up",
        "n",
        "on_ground",
        "t_d",
        "t_e",
        "t_n",
        "t_vd",
        "t_ve",
        "t_vn",
        "t_yaw",
        "t_yaw_left",
        "t_yaw_rate",
        "v_down_limit",
        "v_mode",
        "v_up_limit",
        "vd",
        "ve",
        "vn",
        "wind_e",
        "wind_est_e",
        "wind_est_n",
        "wind_n",
        "yaw",
        "yaw_mode",
        "yaw_rate",
        "yaw_rate_max",
        "yaw_turned",
    )

    def __init__(
        self,
        *,
        max_speed: float = 12.0,
        accel_xy: float = 3.0,
        accel_z: float = 4.0,
        max_up: float = 3.0,
        max_down: float = 1.5,
        yaw_rate_max_dps: float = 60.0,
    ):
        self.n = self.e = self.d = 0.0
        self.vn = self.ve = self.vd = 0.0
        self.air_n = self.air_e = 0.0
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.max_speed = max_speed
        self.accel_xy = accel_xy
        self.accel_z = accel_z
        self.max_up = max_up
        self.max_down = max_down
        self.yaw_rate_max = math.radians(yaw_rate_max_dps)
        self.wind_n = self.wind_e = 0.0
        self.wind_est_n = self.wind_est_e = 0.0
        self.on_ground = True
        self.distance_m = 0.0
        #: Yaw rotated since start, radians, clockwise positive (not wrapped): turns for tests.
        self.yaw_turned = 0.0
        self.t_yaw_left = 0.0
        self.hold_here()

    # --- demands ------------------------------------------------------------------------------
    def hold_here(self, brake_accel: float | None = None, brake_delay_s: float = 0.0) -> None:
        """Stop and hold the current position, altitude and yaw.

        The hold point is where braking ends, not where the command arrived (snapping back to it
        would overshoot and fly back): ``v²/2a`` ahead at the horizontal acceleration limit, or at
        ``brake_accel`` when a firmware brakes harder, plus ``brake_delay_s`` of travel while a
        jerk-limited controller ramps its deceleration up. An explicit brake never speeds up
        towards its point."""
        self.h_mode = H_POSITION
        self.h_accel = brake_accel or self.accel_xy
        gs = math.hypot(self.vn, self.ve)
        lead = gs / (2.0 * self.h_accel) + brake_delay_s if self.h_accel > 0 else 0.0
        self.t_n, self.t_e = self.n + self.vn * lead, self.e + self.ve * lead
        self.h_speed = max(gs, BRAKE_MIN_HOLD_SPEED) if brake_accel else self.max_speed
        self.v_mode = V_POSITION
        self.t_d = self.d
        self.v_up_limit, self.v_down_limit = self.max_up, self.max_down
        self.t_vn = self.t_ve = self.t_vd = 0.0
        self.yaw_mode = YAW_ANGLE
        self.t_yaw = self.yaw
        self.t_yaw_rate = 0.0

    def speed(self) -> float:
        return math.sqrt(self.vn * self.vn + self.ve * self.ve + self.vd * self.vd)

    def ground_speed(self) -> float:
        return math.hypot(self.vn, self.ve)

    # --- integration --------------------------------------------------------------------------
    def step(self, dt: float, armed: bool) -> bool:  # noqa: PLR0915 - one inlined hot loop, for speed
        """Advance ``dt`` seconds; returns True at the step the vehicle touches down."""
        if self.on_ground:
            wants_up = armed and (
                (self.v_mode == V_POSITION and self.t_d < self.d - 0.05)
                or (self.v_mode == V_VELOCITY and self.t_vd < -0.05)
            )
            if not wants_up:
                self.vn = self.ve = self.vd = self.air_n = self.air_e = 0.0
                self.yaw_rate = 0.0
                return False
            self.on_ground = False

        # Horizontal: desired ground velocity, minus the learned wind, limited in acceleration.
        if self.h_mode == H_POSITION:
            en = self.t_n - self.n
            ee = self.t_e - self.e
            dist = math.sqrt(en * en + ee * ee)
            if dist > 1e-4:
                v = min(self.h_speed, KP_XY * dist, math.sqrt(2.0 * self.h_accel * dist))
                dvn, dve = en / dist * v, ee / dist * v
            else:
                dvn = dve = 0.0
        else:
            dvn, dve = self.t_vn, self.t_ve
            v = math.sqrt(dvn * dvn + dve * dve)
            if v > self.max_speed:
                dvn, dve = dvn / v * self.max_speed, dve / v * self.max_speed
        k = dt / WIND_TAU_S
        self.wind_est_n += (self.wind_n - self.wind_est_n) * k
        self.wind_est_e += (self.wind_e - self.wind_est_e) * k
        cn = dvn - self.wind_est_n - self.air_n
        ce = dve - self.wind_est_e - self.air_e
        dv = math.sqrt(cn * cn + ce * ce)
        max_dv = self.h_accel * dt
        if dv > max_dv:
            cn, ce = cn / dv * max_dv, ce / dv * max_dv
        self.air_n += cn
        self.air_e += ce
        self.vn = self.air_n + self.wind_n
        self.ve = self.air_e + self.wind_e

        # Vertical.
        if self.v_mode == V_POSITION:
            ed = self.t_d - self.d
            dvd = KP_Z * ed
            if ed != 0.0:
                dvd = math.copysign(min(abs(dvd), math.sqrt(2.0 * self.accel_z * abs(ed))), ed)
        else:
            dvd = self.t_vd
        dvd = max(-self.v_up_limit, min(self.v_down_limit, dvd))
        cd = dvd - self.vd
        max_dv = self.accel_z * dt
        if cd > max_dv:
            cd = max_dv
        elif cd < -max_dv:
            cd = -max_dv
        self.vd += cd

        # Yaw.
        if self.yaw_mode == YAW_RATE:
            rate = self.t_yaw_rate
        elif self.yaw_mode == YAW_TURN:
            left = self.t_yaw_left
            rate = math.copysign(min(KP_YAW * abs(left), self.yaw_rate_max), left)
            if abs(rate * dt) >= abs(left):
                rate = left / dt
                self.yaw_mode, self.t_yaw = YAW_ANGLE, (self.yaw + left) % TWO_PI
            self.t_yaw_left = left - rate * dt
        else:
            target = self.t_yaw
            if self.yaw_mode == YAW_TRAVEL and dvn * dvn + dve * dve > 1.0:
                target = math.atan2(dve, dvn)
                self.t_yaw = target
            rate = KP_YAW * wrap_pi(target - self.yaw)
        rate = max(-self.yaw_rate_max, min(self.yaw_rate_max, rate))
        self.yaw_rate = rate
        self.yaw = (self.yaw + rate * dt) % TWO_PI
        self.yaw_turned += rate * dt

        sn, se, sd = self.vn * dt, self.ve * dt, self.vd * dt
        self.n += sn
        self.e += se
        self.d += sd
        self.distance_m += math.sqrt(sn * sn + se * se + sd * sd)
        if self.d >= 0.0 and self.vd >= 0.0:
            self.d = 0.0
            self.vn = self.ve = self.vd = self.air_n = self.air_e = 0.0
            self.yaw_rate = 0.0
            self.on_ground = True
            return True
        return False
