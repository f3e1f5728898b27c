"""What the PX4 and ArduPilot drivers share: link plumbing, guards, arming, the setpoint streamer.

A driver instance is built over an already-identified :class:`MavLink`; each subclass supplies the
autopilot's own way of doing each operation. Guards run first so a refusal names the real cause
("disarmed", "no home position yet") instead of whatever the autopilot would answer.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from agent import geo
from agent.mavlink.connection import mavutil
from agent.mavlink.driver import (
    CommandRejected,
    FlightController,
    NotConnected,
    Setpoint,
    StateListener,
    TextListener,
)
from agent.mavlink.link import MavLink, mav_result_name
from agent.mavlink.setpoints import LocalTarget, encode_setpoint, hold_setpoint, is_hold, shift_position
from agent.mavlink.vehicle import GlobalPosition, VehicleState

log = logging.getLogger(__name__)
mavlink = mavutil.mavlink

#: STATUSTEXT prefixes that explain a refused arm (ArduPilot, then PX4).
ARM_REASON_PREFIXES = ("PreArm:", "Arm:", "Preflight Fail", "Arming denied", "Arming refused")
#: How long to wait after a refused arm for the STATUSTEXT that explains it.
_REASON_GRACE_S = 0.3
#: Heartbeats but none of the requested streams for this long means they need asking for again;
#: streams but no position estimate for this long means the autopilot is not ready yet.
STREAM_STALE_S = 3.0


class SetpointStreamer:
    """Sends the current setpoint message at a fixed rate from its own thread until stopped."""

    def __init__(self, link: MavLink, rate_hz: float):
        self._link = link
        self._period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._message: Any = None
        self._sent = 0
        self._sent_cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()

    @property
    def active(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def set(self, build: Any) -> None:
        """Stream ``build(time_boot_ms)``'s message from now on (starting the thread if needed)."""
        with self._lock:
            self._message = build
        if not self.active:
            self._stop.clear()
            with self._lock:
                self._sent = 0
            self._thread = threading.Thread(target=self._run, name="mavlink-setpoints", daemon=True)
            self._thread.start()

    def wait_sent(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` messages went out since the stream started (PX4 wants a flow first)."""
        deadline = time.monotonic() + timeout_s
        with self._sent_cond:
            while self._sent < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._sent_cond.wait(left)
        return True

    def stop(self) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=1.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                build = self._message
            try:
                self._link.send(build(int((time.monotonic() - self._t0) * 1000)))
            except NotConnected as exc:
                log.debug("setpoint not sent: %s", exc)
            with self._sent_cond:
                self._sent += 1
                self._sent_cond.notify_all()
            self._stop.wait(self._period_s)


class MavlinkDriver(FlightController):
    """Common half of a driver; subclasses implement the autopilot-specific operations."""

    #: (message id, rate in Hz or None for the ``stream_rate_hz`` option) requested at link-up.
    STREAMS: tuple[tuple[int, float | None], ...] = ()

    def __init__(
        self,
        link: MavLink,
        *,
        stream_rate_hz: float = 10.0,
        setpoint_rate_hz: float = 20.0,
    ):
        self.link = link
        self.stream_rate_hz = stream_rate_hz
        self.ready = threading.Event()
        self.streamer = SetpointStreamer(link, setpoint_rate_hz)
        self._setpoint: Setpoint | None = None
        self._offboard_confirmed = False
        self._last_position_s = self._last_stream_s = time.monotonic()
        self._last_stream_request_s = 0.0
        #: Said that the autopilot has no position estimate yet (once, until it has one).
        self._said_not_ready = False
        self._stream_names = {
            mavlink.mavlink_map[msg_id].msgname for msg_id, _ in self.STREAMS if msg_id in mavlink.mavlink_map
        }
        link.on_link_up = self._on_link_up
        link.message_hooks.append(self._on_message)

    # --- lifecycle and state ----------------------------------------------------------------------
    def start(self) -> None:
        self.link.start()

    def wait_connected(self, timeout_s: float) -> bool:
        return self.ready.wait(timeout_s)

    def close(self) -> None:
        self.streamer.stop()
        self.link.close()

    def state(self) -> VehicleState:
        return self.link.state()

    def add_listener(self, on_state: StateListener, on_text: TextListener | None = None) -> None:
        self.link.add_listener(on_state, on_text)

    @property
    def offboard_active(self) -> bool:
        return self.streamer.active

    def stop_stream(self) -> None:
        """Stop streaming setpoints (any other command ends offboard) and re-derive the mode name."""
        if self.streamer.active:
            self.streamer.stop()
            self.link.refresh_mode()

    # --- link-up work: streams and home -------------------------------------------------------------
    def _on_link_up(self, reason: str) -> None:
        log.info("requesting streams after %s", reason)
        self._last_stream_request_s = self._last_position_s = self._last_stream_s = time.monotonic()
        self._said_not_ready = False
        for message_id, rate_hz in self.STREAMS:
            self.request_interval(message_id, rate_hz or self.stream_rate_hz)
        self.request_home()
        self.ready.set()

    def request_interval(self, message_id: int, rate_hz: float) -> bool:
        try:
            result = self.link.command(
                "streams", mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, 1e6 / rate_hz)
            )
        except (CommandRejected, NotConnected) as exc:
            log.warning("message %d interval not set: %s", message_id, exc)
            return False
        if result != mavlink.MAV_RESULT_ACCEPTED:
            log.info("message %d interval refused (result %d)", message_id, result)
        return result == mavlink.MAV_RESULT_ACCEPTED

    def request_home(self) -> None:
        try:
            self.link.command(
                "home", mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,)
            )
        except (CommandRejected, NotConnected) as exc:
            log.warning("home position not requested: %s", exc)

    def _on_message(self, msg: Any) -> None:
        """Reader-thread hook; subclasses extending it call super(). Keep it quick."""
        kind = msg.get_type()
        if kind in self._stream_names:
            self._last_stream_s = time.monotonic()
        if kind == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):  # zeros: no estimate yet
            self._position_arrived()
        if kind == "HEARTBEAT":
            self._check_streams()
        if kind != "HEARTBEAT" or not self.streamer.active:
            return
        if self.in_offboard_mode(msg.custom_mode):
            self._offboard_confirmed = True
        elif self._offboard_confirmed:
            # The autopilot left offboard on its own (RC takeover, failsafe): stop streaming.
            log.info("autopilot left offboard control; setpoint stream stopped")
            self._offboard_confirmed = False
            self.streamer.stop()
            self.link.refresh_mode()

    def _position_arrived(self) -> None:
        now = time.monotonic()
        if self._said_not_ready:
            self._said_not_ready = False
            log.info(
                "the autopilot has a position estimate, after %.0f s without", now - self._last_position_s
            )
        self._last_position_s = now

    def _check_streams(self) -> None:
        """Re-request streams when none flows while heartbeats do: an autopilot that restarted too
        quickly for the watchdog (ArduPilot then streams nothing) looks like this. Streams without
        a position are an autopilot still estimating it (PX4 sends none for 30-45 s after boot):
        that is said once, and nothing is asked again."""
        if not self.ready.is_set():
            return
        now = time.monotonic()
        if now - self._last_stream_s > STREAM_STALE_S:
            if now - self._last_stream_request_s > STREAM_STALE_S:
                self._last_stream_request_s = now
                log.warning("no telemetry for %.0f s; requesting streams again", now - self._last_stream_s)
                self.link.request_link_up("streams stale")
        elif now - self._last_position_s > STREAM_STALE_S and not self._said_not_ready:
            self._said_not_ready = True
            log.warning(
                "the autopilot is not ready yet: no position estimate for %.0f s (its telemetry flows); "
                "it cannot arm or fly until it has one",
                now - self._last_position_s,
            )

    def in_offboard_mode(self, custom_mode: int) -> bool:
        """Whether ``custom_mode`` is the mode that follows our streamed setpoints."""
        raise NotImplementedError

    # --- guards ------------------------------------------------------------------------------------
    def connected_state(self, operation: str) -> VehicleState:
        state = self.link.state()
        if not state.connected:
            raise NotConnected(f"{operation}: no flight controller connected")
        return state

    def armed_state(self, operation: str) -> VehicleState:
        state = self.connected_state(operation)
        if not state.armed:
            raise CommandRejected(operation, "disarmed")
        return state

    def home_of(self, operation: str, state: VehicleState) -> GlobalPosition:
        if state.home is None:
            raise CommandRejected(operation, "no home position yet")
        return state.home

    def position_of(self, operation: str, state: VehicleState) -> GlobalPosition:
        if state.position is None:
            raise CommandRejected(operation, "no position estimate yet")
        return state.position

    def wait_mode(self, custom_mode: int, timeout_s: float | None = None) -> bool:
        """True once a HEARTBEAT reports ``custom_mode`` (at once if it already does)."""
        if self.link.decoder.custom_mode == custom_mode:
            return True
        timeout_s = self.link.ack_timeout_s if timeout_s is None else timeout_s
        found = self.link.wait_for(
            lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == custom_mode, timeout_s
        )
        return found is not None or self.link.decoder.custom_mode == custom_mode

    # --- arming ------------------------------------------------------------------------------------
    def arm(self) -> None:
        self.connected_state("arm")
        self.before_arm()
        self._arm_disarm("arm", 1.0)
        self.request_home()  # both autopilots set home at arming

    def disarm(self) -> None:
        self.connected_state("disarm")
        self.stop_stream()
        self._arm_disarm("disarm", 0.0)

    def before_arm(self) -> None:
        """Autopilot-specific preparation (ArduPilot arms in GUIDED)."""

    def _arm_disarm(self, operation: str, value: float) -> None:
        sent_s = time.monotonic()
        result = self.link.command(operation, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (value,))
        if result == mavlink.MAV_RESULT_ACCEPTED:
            # Wait for the HEARTBEAT that shows it, so the next command's guard sees the new state.
            want = bool(value)
            if self.link.state().armed != want:
                self.link.wait_for(
                    lambda m: (
                        m.get_type() == "HEARTBEAT"
                        and bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) == want
                    ),
                    self.link.ack_timeout_s,
                )
            return
        reasons = self.refusal_reasons(operation, sent_s)
        raise CommandRejected(
            operation, "; ".join(reasons) or f"denied by autopilot ({mav_result_name(result)})"
        )

    def refusal_reasons(self, operation: str, sent_s: float) -> list[str]:
        """Why the autopilot refused ``operation`` sent at ``sent_s``: every reason STATUSTEXT from
        a second before it (periodic pre-arm reports count) and, when none came with the answer, the
        first to follow within a short grace."""
        since_s = sent_s - 1.0
        reasons = self.link.texts_since(ARM_REASON_PREFIXES, since_s)
        if not reasons:
            self.link.wait_for(
                lambda m: m.get_type() == "STATUSTEXT" and str(m.text).startswith(ARM_REASON_PREFIXES),
                _REASON_GRACE_S,
            )
            reasons = self.link.texts_since(ARM_REASON_PREFIXES, since_s)
        return reasons

    # --- offboard ----------------------------------------------------------------------------------
    def local_position(self, state: VehicleState) -> tuple[float, float, float] | None:
        """Where the vehicle is in the autopilot's local NED frame, for "hold" setpoints."""
        decoder = self.link.decoder
        if decoder.local_ned_m is not None:
            return decoder.local_ned_m
        if decoder.local_origin is not None and state.position is not None:
            return geo.ned_between(decoder.local_origin, state.position)
        return None

    def home_in_local_frame(self, operation: str, state: VehicleState) -> tuple[float, float, float]:
        """Home in metres north/east/down of the autopilot's local origin.

        Both autopilots measure LOCAL_NED from the estimator's origin (GPS_GLOBAL_ORIGIN), set
        where it first had a position, not from home, which moves to wherever the vehicle is armed.
        """
        origin = self.link.decoder.local_origin
        if origin is None:
            raise CommandRejected(
                operation, "the autopilot's local origin (GPS_GLOBAL_ORIGIN) is not known yet"
            )
        return geo.ned_between(origin, self.home_of(operation, state))

    def build_setpoint(self, operation: str, sp: Setpoint) -> Any:
        """A ``time_boot_ms -> message`` builder for the streamer; CommandRejected when ``sp`` is unusable.
        A position setpoint's axes are metres from home; they are sent from the local origin."""
        state = self.link.state()
        if sp.kind == "position_ned" and not is_hold(sp):
            sp = shift_position(sp, self.home_in_local_frame(operation, state))
        try:
            here = self.local_position(state)
            target = encode_setpoint(sp, local_ned_m=here, heading_deg=state.heading_deg)
        except ValueError as exc:
            raise CommandRejected(operation, str(exc)) from None
        mav = self.link.mav
        ts, tc = self.link.target_system, self.link.target_component
        if isinstance(target, LocalTarget):

            def local(boot_ms: int) -> Any:
                return mav.set_position_target_local_ned_encode(
                    boot_ms, ts, tc, target.frame, target.type_mask, *target.position_m,
                    *target.velocity_mps, 0, 0, 0, target.yaw_rad, target.yaw_rate_radps,
                )  # fmt: skip

            return local

        def attitude(boot_ms: int) -> Any:
            return mav.set_attitude_target_encode(
                boot_ms, ts, tc, target.type_mask, list(target.quaternion), *target.body_rates_radps,
                target.thrust,
            )  # fmt: skip

        return attitude

    def start_offboard(self, setpoint: Setpoint | None = None) -> None:
        self.armed_state("offboard")
        sp = setpoint or hold_setpoint()
        self._offboard_confirmed = False
        self.streamer.set(self.build_setpoint("offboard", sp))
        self._setpoint = sp
        try:
            self.enter_offboard()
        except Exception:
            self.streamer.stop()
            self.link.refresh_mode()
            raise
        self.link.refresh_mode()

    def set_setpoint(self, setpoint: Setpoint) -> None:
        self.connected_state("setpoint")
        if not self.streamer.active:
            raise CommandRejected("setpoint", "offboard is not active")
        self.streamer.set(self.build_setpoint("setpoint", setpoint))
        self._setpoint = setpoint

    def stop_offboard(self) -> None:
        self.connected_state("stop_offboard")
        self.stop_stream()
        self.hold()

    def enter_offboard(self) -> None:
        """Switch the autopilot to follow the streamed setpoints (the stream is already flowing)."""
        raise NotImplementedError
