"""PX4 through its documented MAVLink command interface, the way MAVSDK's action and offboard
plugins drive it.

PX4 acknowledges every command, streams telemetry to an onboard link by default (we still ask
for our rates) and takes AMSL altitudes. Offboard needs setpoints flowing before OFFBOARD is
accepted and falls back on its own when they stop (COM_OF_LOSS_T).
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import queue
import time
from typing import Any

from agent.mavlink import libevents, px4_events
from agent.mavlink.base import ARM_REASON_PREFIXES, MavlinkDriver
from agent.mavlink.connection import mavutil
from agent.mavlink.driver import CommandRejected, GlobalTarget
from agent.mavlink.link import MavLink
from agent.mavlink.modes import (
    PX4_AUTO_LOITER,
    PX4_AUTO_MISSION,
    PX4_AUTO_TAKEOFF,
    PX4_MAIN_AUTO,
    PX4_MAIN_OFFBOARD,
    px4_custom_mode,
    px4_split,
)

log = logging.getLogger(__name__)
mavlink = mavutil.mavlink

NAN = float("nan")
#: Setpoints PX4 must have received before it accepts OFFBOARD (MAVSDK primes the same way).
_PRIMING_SETPOINTS = 5


class Px4Driver(MavlinkDriver):
    """FlightController for PX4 (HEARTBEAT.autopilot MAV_AUTOPILOT_PX4)."""

    STREAMS = (
        (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, None),
        (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, None),
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, None),
        (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 2.0),
        (mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, 1.0),
        (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 2.0),
        (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0),
        (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 1.0),
        (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 1.0),
    )

    def __init__(self, link: MavLink, *, setpoint_rate_hz: float = 20.0, **options: Any):
        libevents.register(mavlink)  # before the first EVENT arrives
        super().__init__(link, setpoint_rate_hz=setpoint_rate_hz, **options)
        self._rtl_alt_m: float | None = None
        #: Recent EVENTs (monotonic time of arrival, message): PX4's refusal reasons.
        self._events: collections.deque[tuple[float, Any]] = collections.deque(maxlen=64)

    def _on_message(self, msg: Any) -> None:
        super()._on_message(msg)
        if msg.get_type() == "EVENT" and msg.destination_system in (0, self.link.system_id):
            self._events.append((time.monotonic(), msg))

    def refusal_reasons(self, operation: str, sent_s: float) -> list[str]:
        """PX4 v1.15 refuses with an EVENT, not a STATUSTEXT, and reports the failing checks only
        when they change: ask for a fresh health and arming report (MAV_CMD_RUN_PREARM_CHECKS)
        and word its events, after the refusal's own and any reason STATUSTEXT (older PX4)."""
        texts = self.link.texts_since(ARM_REASON_PREFIXES, sent_s - 1.0)
        events = [e for stamp, e in list(self._events) if stamp >= sent_s - 1.0]
        if operation == "arm":
            events += self._prearm_report()
        reasons: list[str] = []
        for text in [px4_events.describe(e) for e in events if px4_events.is_reason(e)] + texts:
            # A check's STATUSTEXT says what its event says.
            if text not in reasons and text.removeprefix("Preflight Fail: ") not in reasons:
                reasons.append(text)
        return reasons

    def _prearm_report(self) -> list[Any]:
        """The events of a health and arming report PX4 sends on request (empty if it sends none)."""
        asked_s = time.monotonic()
        with self.link.expect(lambda m: m.get_type() == "EVENT" and m.id == px4_events.REPORT_END) as ends:
            try:
                result = self.link.command("checks", mavlink.MAV_CMD_RUN_PREARM_CHECKS)
            except CommandRejected as exc:
                log.info("no health and arming report: %s", exc.reason)
                return []
            if result != mavlink.MAV_RESULT_ACCEPTED:
                return []
            with contextlib.suppress(queue.Empty):
                ends.get(timeout=self.link.ack_timeout_s)  # the report may also end before the ACK
        return [e for stamp, e in list(self._events) if stamp >= asked_s]

    def _set_mode(self, operation: str, main: int, sub: int = 0) -> None:
        """DO_SET_MODE with PX4's main/sub modes; the armed bit is kept as MAVSDK does."""
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.link.state().armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        self.link.command_ok(operation, mavlink.MAV_CMD_DO_SET_MODE, (base, main, sub))

    def before_arm(self) -> None:
        """Arm in Hold: v1.15 accepts NAV_TAKEOFF while disarmed and climbs at the next arm, and
        arming in MISSION starts the mission; a takeoff or mission another client left pending must
        not start because the agent armed."""
        main, sub = px4_split(self.link.decoder.custom_mode or 0)
        if main == PX4_MAIN_AUTO and sub in (PX4_AUTO_TAKEOFF, PX4_AUTO_MISSION):
            log.warning(
                "autopilot in %s while disarmed: switching to Hold before arming",
                "TAKEOFF" if sub == PX4_AUTO_TAKEOFF else "MISSION",
            )
            self._set_mode("arm", PX4_MAIN_AUTO, PX4_AUTO_LOITER)
            if not self.wait_mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_LOITER)):
                raise CommandRejected("arm", "Hold not confirmed by heartbeat")

    def takeoff(self, relative_alt_m: float) -> None:
        state = self.armed_state("takeoff")
        home = self.home_of("takeoff", state)
        self.stop_stream()
        self.link.command_ok(
            "takeoff",
            mavlink.MAV_CMD_NAV_TAKEOFF,
            (NAN, 0, 0, NAN, NAN, NAN, home.alt_amsl_m + relative_alt_m),
        )

    def land(self) -> None:
        self.armed_state("land")
        self.stop_stream()
        self.link.command_ok("land", mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, NAN, NAN, NAN, NAN))

    def return_to_launch(self, min_relative_alt_m: float) -> None:
        self.armed_state("return")
        self.stop_stream()
        if self._rtl_alt_m != min_relative_alt_m:
            try:
                self.link.set_param(
                    "return", "RTL_RETURN_ALT", min_relative_alt_m, mavlink.MAV_PARAM_TYPE_REAL32
                )
                self._rtl_alt_m = min_relative_alt_m
            except CommandRejected as exc:
                # Returning matters more than the altitude: fly home at PX4's configured one.
                log.warning("return altitude not set, returning anyway: %s", exc.reason)
        self.link.command_ok("return", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    def _reposition(self, operation: str, target: GlobalTarget) -> None:
        self.link.command_ok(
            operation,
            mavlink.MAV_CMD_DO_REPOSITION,
            (
                -1 if target.speed_mps is None else target.speed_mps,
                mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                0,
                NAN if target.yaw_deg is None else math.radians(target.yaw_deg),
                target.lat_deg,
                target.lon_deg,
                target.alt_amsl_m,
            ),
            use_int=True,
            frame=mavlink.MAV_FRAME_GLOBAL,
        )

    def goto(self, target: GlobalTarget) -> None:
        self.armed_state("goto")
        self.stop_stream()
        self._reposition("goto", target)

    def hold(self) -> None:
        """Stop and hold, with DO_REPOSITION and no coordinates: the navigator's pause.

        A reposition runs inside AUTO.LOITER, so switching to AUTO.LOITER would leave a running
        goto flying on. With latitude, longitude, altitude and yaw all NaN the navigator instead
        holds where its own jerk-limited braking ends (MPC_ACC_HOR, MPC_JERK_AUTO) with the heading
        it has: no overshoot and fly-back, as a target at the current position gives at speed,
        and no turn. A vehicle still taking off holds where it is."""
        self.armed_state("hold")
        self.stop_stream()
        self.link.command_ok(
            "hold",
            mavlink.MAV_CMD_DO_REPOSITION,
            (-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, NAN, NAN, NAN, NAN),
            use_int=True,
            frame=mavlink.MAV_FRAME_GLOBAL,
        )

    def set_heading(self, heading_deg: float, clockwise: bool | None = None) -> None:
        # DO_REPOSITION's yaw (radians in v1.15) is absolute and flown the shortest way.
        state = self.armed_state("heading")
        here = self.position_of("heading", state)
        self.stop_stream()
        self._reposition("heading", GlobalTarget(here.lat_deg, here.lon_deg, here.alt_amsl_m, heading_deg))

    def enter_offboard(self) -> None:
        if self.link.decoder.custom_mode == px4_custom_mode(PX4_MAIN_OFFBOARD):
            return
        if not self.streamer.wait_sent(_PRIMING_SETPOINTS, self.link.ack_timeout_s):
            raise CommandRejected("offboard", "setpoints are not flowing")
        self._set_mode("offboard", PX4_MAIN_OFFBOARD)

    def in_offboard_mode(self, custom_mode: int) -> bool:
        return custom_mode == px4_custom_mode(PX4_MAIN_OFFBOARD)
