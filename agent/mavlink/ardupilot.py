"""ArduPilot Copter, flown in GUIDED (and stopped in BRAKE), as observed on ArduCopter 4.7 SITL.

Copter streams nothing until asked, takes relative altitudes, silently ignores position targets
outside GUIDED and never acknowledges them: a goto is confirmed by its POSITION_TARGET_GLOBAL_INT
echo (reported AMSL, frame 0). Everything the agent flies happens in GUIDED, so the reported mode
name inside GUIDED comes from what the agent is doing (takeoff, offboard or hold).
"""

from __future__ import annotations

import logging
import math
import queue
from typing import Any

from agent.mavlink.base import MavlinkDriver
from agent.mavlink.connection import mavutil
from agent.mavlink.driver import CommandRejected, GlobalTarget
from agent.mavlink.link import MavLink
from agent.mavlink.modes import COPTER_BRAKE, COPTER_GUIDED, COPTER_RTL, ModeName, copter_mode
from agent.mavlink.vehicle import GlobalPosition

log = logging.getLogger(__name__)
mavlink = mavutil.mavlink

#: SET_POSITION_TARGET_GLOBAL_INT type_mask: position only (velocity, acceleration, yaw ignored).
POSITION_ONLY = 0x0DF8
#: The same with the yaw field used.
POSITION_AND_YAW = POSITION_ONLY & ~0x0400
#: A takeoff counts as climbing until this fraction of its altitude (the core's goto gate too).
TAKEOFF_DONE_FRACTION = 0.95
#: Echo tolerances: 1e-7 degree units of the int fields, and metres.
_ECHO_LATLON_UNITS = 3
_ECHO_ALT_M = 0.3


class ArduPilotDriver(MavlinkDriver):
    """FlightController for ArduPilot Copter (HEARTBEAT.autopilot MAV_AUTOPILOT_ARDUPILOTMEGA)."""

    STREAMS = (
        (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, None),
        (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, None),
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, None),
        (mavlink.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, None),
        (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 2.0),
        (mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, 1.0),
        (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 2.0),
        (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0),
        (mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 2.0),
        (mavlink.MAVLINK_MSG_ID_VFR_HUD, 2.0),
        (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 1.0),
        (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 1.0),
    )

    def __init__(self, link: MavLink, *, setpoint_rate_hz: float = 10.0, **options: Any):
        super().__init__(link, setpoint_rate_hz=setpoint_rate_hz, **options)
        self._takeoff_target_m: float | None = None
        self._rtl_alt_cm: int | None = None
        link.decoder.mode_namer = self._mode_name

    # --- mode naming and takeoff tracking -----------------------------------------------------------
    def _mode_name(self, custom_mode: int) -> ModeName:
        return copter_mode(
            custom_mode, offboard=self.streamer.active, taking_off=self._takeoff_target_m is not None
        )

    def _end_takeoff(self) -> None:
        if self._takeoff_target_m is not None:
            self._takeoff_target_m = None
            self.link.refresh_mode()

    def _on_message(self, msg: Any) -> None:
        super()._on_message(msg)
        if self._takeoff_target_m is None:
            return
        kind = msg.get_type()
        left_guided = kind == "HEARTBEAT" and (
            msg.custom_mode != COPTER_GUIDED or not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        )
        climbed = (
            kind == "GLOBAL_POSITION_INT"
            and msg.relative_alt / 1000.0 >= TAKEOFF_DONE_FRACTION * self._takeoff_target_m
        )
        if left_guided or climbed:
            self._end_takeoff()

    def in_offboard_mode(self, custom_mode: int) -> bool:
        return custom_mode == COPTER_GUIDED

    # --- helpers -----------------------------------------------------------------------------------
    def _set_mode(self, operation: str, mode: int, label: str) -> None:
        """DO_SET_MODE, then wait until HEARTBEAT shows the mode (the ACK alone is not the switch)."""
        if self.link.decoder.custom_mode == mode:
            return
        self.link.command_ok(
            operation, mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        )
        if not self.wait_mode(mode):
            raise CommandRejected(operation, f"{label} not confirmed by heartbeat")

    def _ensure_guided(self, operation: str) -> None:
        self._set_mode(operation, COPTER_GUIDED, "GUIDED")

    def _fly_to(  # noqa: PLR0917 - a position target's fields
        self,
        operation: str,
        lat_deg: float,
        lon_deg: float,
        alt_amsl_m: float,
        home: GlobalPosition,
        yaw_deg: float | None = None,
    ) -> None:
        """Send a GUIDED position target and wait for its echo, resending on each attempt.
        Without ``yaw_deg`` Copter turns to face the target."""
        lat_int, lon_int = round(lat_deg * 1e7), round(lon_deg * 1e7)
        relative_alt = alt_amsl_m - home.alt_amsl_m
        link = self.link

        def is_echo(msg: Any) -> bool:
            if msg.get_type() != "POSITION_TARGET_GLOBAL_INT":
                return False
            expected_alt = alt_amsl_m if msg.coordinate_frame == mavlink.MAV_FRAME_GLOBAL else relative_alt
            return (
                abs(msg.lat_int - lat_int) <= _ECHO_LATLON_UNITS
                and abs(msg.lon_int - lon_int) <= _ECHO_LATLON_UNITS
                and abs(msg.alt - expected_alt) <= _ECHO_ALT_M
            )

        mask, yaw_rad = (POSITION_ONLY, 0.0) if yaw_deg is None else (POSITION_AND_YAW, math.radians(yaw_deg))
        message = link.mav.set_position_target_global_int_encode(
            0, link.target_system, link.target_component, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mask, lat_int, lon_int, relative_alt, 0, 0, 0, 0, 0, 0, yaw_rad, 0,
        )  # fmt: skip
        with link.expect(is_echo) as inbox:
            for _ in range(link.command_attempts):
                link.send(message)
                try:
                    inbox.get(timeout=link.ack_timeout_s / link.command_attempts)
                    return
                except queue.Empty:
                    continue
        raise CommandRejected(operation, f"no position target echo within {link.ack_timeout_s:g} s")

    def _yaw(self, operation: str, heading_deg: float, clockwise: bool | None = None) -> None:
        """CONDITION_YAW to an absolute heading: the shortest way, or the way ``clockwise`` says
        (direction ±1 makes Copter go that way even beyond 180 degrees)."""
        direction = 0 if clockwise is None else (1 if clockwise else -1)
        self.link.command_ok(operation, mavlink.MAV_CMD_CONDITION_YAW, (heading_deg % 360.0, 0, direction, 0))

    # --- operations --------------------------------------------------------------------------------
    def before_arm(self) -> None:
        self._ensure_guided("arm")

    def takeoff(self, relative_alt_m: float) -> None:
        self.armed_state("takeoff")
        self.stop_stream()
        self._ensure_guided("takeoff")
        self.link.command_ok("takeoff", mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, relative_alt_m))
        self._takeoff_target_m = relative_alt_m
        self.link.refresh_mode()

    def land(self) -> None:
        self.armed_state("land")
        self.stop_stream()
        self._end_takeoff()
        self.link.command_ok("land", mavlink.MAV_CMD_NAV_LAND)

    def return_to_launch(self, min_relative_alt_m: float) -> None:
        self.armed_state("return")
        self.stop_stream()
        self._end_takeoff()
        rtl_alt_cm = round(min_relative_alt_m * 100)
        if self._rtl_alt_cm != rtl_alt_cm:
            try:
                self.link.set_param("return", "RTL_ALT", rtl_alt_cm, mavlink.MAV_PARAM_TYPE_INT32)
                self._rtl_alt_cm = rtl_alt_cm
            except CommandRejected as exc:
                # Returning matters more than the altitude: fly home at the configured RTL_ALT.
                log.warning("return altitude not set, returning anyway: %s", exc.reason)
        self._set_mode("return", COPTER_RTL, "RTL")

    def goto(self, target: GlobalTarget) -> None:
        state = self.armed_state("goto")
        home = self.home_of("goto", state)
        self.stop_stream()
        self._ensure_guided("goto")
        self._end_takeoff()  # a position target abandons a climbing takeoff
        if target.speed_mps is not None:
            self.link.command_ok("goto", mavlink.MAV_CMD_DO_CHANGE_SPEED, (1, target.speed_mps, -1, 0))
        self._fly_to("goto", target.lat_deg, target.lon_deg, target.alt_amsl_m, home)
        # After the target: a new target resets Copter's yaw to "face the destination".
        self._yaw("goto", state.heading_deg if target.yaw_deg is None else target.yaw_deg)

    def hold(self) -> None:
        """Stop and hold in BRAKE: Copter stops as fast as it can (BRAKE_MODE_DECEL_RATE) and keeps
        its heading. A GUIDED target at the current position would overshoot it at speed, turn
        round to face it and fly back. Where BRAKE is refused (it needs a position estimate),
        GUIDED holds the current position with the current heading instead."""
        state = self.armed_state("hold")
        self.stop_stream()
        self._end_takeoff()
        try:
            self._set_mode("hold", COPTER_BRAKE, "BRAKE")
            return
        except CommandRejected as exc:
            log.warning("BRAKE refused (%s); holding in GUIDED", exc.reason)
        home = self.home_of("hold", state)
        here = self.position_of("hold", state)
        self._ensure_guided("hold")  # LOITER would need an RC; GUIDED holds a target
        self.link.refresh_mode()
        self._fly_to("hold", here.lat_deg, here.lon_deg, here.alt_amsl_m, home, state.heading_deg)

    def set_heading(self, heading_deg: float, clockwise: bool | None = None) -> None:
        self.armed_state("heading")
        self.stop_stream()
        self._ensure_guided("heading")
        self.link.refresh_mode()
        self._yaw("heading", heading_deg, clockwise)

    def enter_offboard(self) -> None:
        self._end_takeoff()
        self._ensure_guided("offboard")
