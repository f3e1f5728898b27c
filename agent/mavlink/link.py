"""The MAVLink link to one flight controller: reader thread, our heartbeat, watchdog, commands.

One reader thread owns receiving: it decodes every message into the :class:`VehicleState`
snapshot, wakes whoever waits for a reply (COMMAND_ACK, PARAM_VALUE, a mode in HEARTBEAT), sends
our own 1 Hz HEARTBEAT and watches the autopilot's. Listeners run on a separate dispatch thread,
so a listener that calls a blocking driver method cannot starve the reader of the very ACK it
waits for. Link-up work (stream requests after connect, reconnect or reboot) runs on its own
thread for the same reason.
"""

from __future__ import annotations

import collections
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from typing import Any

from agent.mavlink.connection import (
    OUR_COMPONENT_ID,
    OUR_SYSTEM_ID,
    LinkAddress,
    LinkClosed,
    mavutil,
    open_link,
)
from agent.mavlink.decode import MAV_AUTOPILOT_INVALID, StateDecoder, autopilot_of
from agent.mavlink.driver import CommandRejected, NotConnected, StateListener, TextListener
from agent.mavlink.vehicle import Autopilot, VehicleState

log = logging.getLogger(__name__)
mavlink = mavutil.mavlink

#: Heartbeats from these vehicle types are other ground software, never the flight controller.
_NOT_AUTOPILOTS = frozenset(
    {
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_CAMERA,
        mavlink.MAV_TYPE_ADSB,
    }
)
#: A timestamp this far behind the newest one means the autopilot restarted.
_REBOOT_BACKSTEP_MS = 1000

Matcher = Callable[[Any], bool]


#: COMMAND_INT x/y meaning "not given".
INT32_MAX = 0x7FFFFFFF


def _int_degrees(degrees: float) -> int:
    """COMMAND_INT's x/y: degrees * 1e7, INT32_MAX for NaN."""
    return INT32_MAX if math.isnan(degrees) else round(degrees * 1e7)


def mav_result_name(result: int) -> str:
    enum = mavlink.enums["MAV_RESULT"]
    return enum[result].name if result in enum else f"MAV_RESULT {result}"


class MavLink:
    """A connection to one autopilot, opened lazily and reopened when a stream link drops."""

    def __init__(
        self,
        address: LinkAddress,
        *,
        system_id: int = OUR_SYSTEM_ID,
        component_id: int = OUR_COMPONENT_ID,
        heartbeat_timeout_s: float = 3.0,
        ack_timeout_s: float = 1.5,
        command_attempts: int = 3,
    ):
        self.address = address
        self.system_id = system_id
        self.component_id = component_id
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.ack_timeout_s = ack_timeout_s
        self.command_attempts = max(1, command_attempts)
        self.decoder = StateDecoder()
        self.target_system = 0
        self.target_component = 0
        self.autopilot: Autopilot = "unknown"
        self.identified = threading.Event()
        #: Called on the reader thread with the autopilot name, once, before any link-up work.
        self.on_identified: Callable[[Autopilot], None] | None = None
        #: Called on the link-up thread with "connect", "reconnect" or "reboot".
        self.on_link_up: Callable[[str], None] | None = None
        #: Called on the reader thread with every message from the autopilot; keep it quick.
        self.message_hooks: list[Callable[[Any], None]] = []
        self.recent_texts: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=32)

        self._conn: Any = None
        self._stop = threading.Event()
        self._send_lock = threading.Lock()
        self._command_lock = threading.Lock()
        self._waiters_lock = threading.Lock()
        self._waiters: list[tuple[Matcher, queue.SimpleQueue[Any]]] = []
        self._listeners: list[tuple[StateListener, TextListener | None]] = []
        self._dispatch = threading.Condition()
        self._pending_state: VehicleState | None = None
        self._pending_texts: collections.deque[tuple[int, str]] = collections.deque()
        self._link_up_lock = threading.Lock()
        self._last_heartbeat_s = 0.0
        self._last_boot_ms: int | None = None
        self._ever_connected = False
        self._reopened = False
        self._threads: list[threading.Thread] = []

    # --- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        if self._threads:
            return
        for target, name in ((self._read_loop, "mavlink-reader"), (self._dispatch_loop, "mavlink-dispatch")):
            thread = threading.Thread(target=target, name=f"{name} {self.address}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def close(self) -> None:
        self._stop.set()
        with self._dispatch:
            self._dispatch.notify_all()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        self._threads.clear()
        self._close_conn()

    def _close_conn(self) -> None:
        with self._send_lock:
            conn, self._conn = self._conn, None
        if conn is not None:
            with suppress(OSError):
                conn.close()

    # --- state and listeners -----------------------------------------------------------------------
    def state(self) -> VehicleState:
        return self.decoder.state

    def add_listener(self, on_state: StateListener, on_text: TextListener | None = None) -> None:
        self._listeners.append((on_state, on_text))

    def publish(self, state: VehicleState) -> None:
        """Hand a snapshot to the dispatch thread; only the newest pending one is delivered."""
        with self._dispatch:
            self._pending_state = state
            self._dispatch.notify()

    def refresh_mode(self) -> None:
        """Re-derive the flight-mode name (the driver's view changed) and publish it."""
        self.publish(self.decoder.refresh_mode())

    def _dispatch_loop(self) -> None:
        while not self._stop.is_set():
            with self._dispatch:
                while self._pending_state is None and not self._pending_texts and not self._stop.is_set():
                    self._dispatch.wait(0.5)
                state, self._pending_state = self._pending_state, None
                texts = list(self._pending_texts)
                self._pending_texts.clear()
            for severity, text in texts:
                for _, on_text in list(self._listeners):
                    if on_text is not None:
                        self._call_listener(on_text, severity, text)
            if state is not None:
                for on_state, _ in list(self._listeners):
                    self._call_listener(on_state, state)

    @staticmethod
    def _call_listener(listener: Callable[..., None], *args: Any) -> None:
        try:
            listener(*args)
        except Exception:  # a listener's bug must not stop telemetry for the others
            log.exception("MAVLink listener %r failed", listener)

    # --- sending -----------------------------------------------------------------------------------
    @property
    def mav(self) -> Any:
        """The pymavlink encoder, for building messages (``link.mav.command_long_encode(...)``)."""
        conn = self._conn
        if conn is None:
            raise NotConnected(f"no link to the flight controller at {self.address}")
        return conn.mav

    def send(self, message: Any) -> None:
        """Send an encoded message; raises NotConnected when the link is down."""
        with self._send_lock:
            conn = self._conn
            if conn is None:
                raise NotConnected(f"no link to the flight controller at {self.address}")
            try:
                conn.mav.send(message)
            except (LinkClosed, OSError) as exc:
                raise NotConnected(f"cannot send to the flight controller: {exc}") from exc

    @contextmanager
    def expect(self, match: Matcher) -> Iterator[queue.SimpleQueue[Any]]:
        """Collect messages matching ``match`` while the block runs (register before sending)."""
        inbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        entry = (match, inbox)
        with self._waiters_lock:
            self._waiters.append(entry)
        try:
            yield inbox
        finally:
            with self._waiters_lock:
                self._waiters.remove(entry)

    def wait_for(self, match: Matcher, timeout_s: float) -> Any | None:
        """The next message matching ``match`` within ``timeout_s``, else None."""
        with self.expect(match) as inbox:
            try:
                return inbox.get(timeout=timeout_s)
            except queue.Empty:
                return None

    def command(
        self,
        operation: str,
        command: int,
        params: tuple[float, ...] = (),
        *,
        use_int: bool = False,
        frame: int = 0,
        timeout_s: float | None = None,
    ) -> int:
        """Send COMMAND_LONG (or COMMAND_INT) and return its MAV_RESULT once acknowledged.

        Retries reuse MAVLink's ``confirmation`` counter (COMMAND_LONG only; COMMAND_INT has none).
        MAV_RESULT_IN_PROGRESS keeps waiting for the final ACK. No ACK at all raises CommandRejected.
        For COMMAND_INT, params 5 and 6 are latitude/longitude in degrees, scaled here to 1e7; NaN
        (not given) is sent as INT32_MAX, MAVLink's "unset" for COMMAND_INT.
        """
        timeout_s = self.ack_timeout_s if timeout_s is None else timeout_s
        p = list(params) + [0.0] * (7 - len(params))
        attempt_s = timeout_s / self.command_attempts

        def is_ack(msg: Any) -> bool:
            return (
                msg.get_type() == "COMMAND_ACK"
                and msg.command == command
                and getattr(msg, "target_system", 0) in (0, self.system_id)
            )

        with self._command_lock, self.expect(is_ack) as inbox:
            for confirmation in range(self.command_attempts):
                if use_int:
                    message = self.mav.command_int_encode(
                        self.target_system, self.target_component, frame, command, 0, 0,
                        p[0], p[1], p[2], p[3], _int_degrees(p[4]), _int_degrees(p[5]), p[6],
                    )  # fmt: skip
                else:
                    message = self.mav.command_long_encode(
                        self.target_system, self.target_component, command, confirmation, *p
                    )
                self.send(message)
                deadline = time.monotonic() + attempt_s
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        ack = inbox.get(timeout=left)
                    except queue.Empty:
                        break
                    if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + timeout_s
                        continue
                    return ack.result
        raise CommandRejected(operation, f"no acknowledgement within {timeout_s:g} s")

    def command_ok(self, operation: str, command: int, params: tuple[float, ...] = (), **kw: Any) -> None:
        """:meth:`command` that raises CommandRejected unless the result is ACCEPTED."""
        result = self.command(operation, command, params, **kw)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandRejected(operation, f"denied by autopilot ({mav_result_name(result)})")

    def set_param(self, operation: str, name: str, value: float, param_type: int) -> None:
        """PARAM_SET, confirmed by the PARAM_VALUE echo; raises CommandRejected when not confirmed."""
        timeout_s = self.ack_timeout_s

        def is_echo(msg: Any) -> bool:
            return msg.get_type() == "PARAM_VALUE" and msg.param_id == name

        with self.expect(is_echo) as inbox:
            for _ in range(self.command_attempts):
                self.send(
                    self.mav.param_set_encode(
                        self.target_system, self.target_component, name.encode(), value, param_type
                    )
                )
                deadline = time.monotonic() + timeout_s / self.command_attempts
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        echo = inbox.get(timeout=left)
                    except queue.Empty:
                        break
                    if abs(echo.param_value - value) <= 1e-3 * max(1.0, abs(value)):
                        return
                    raise CommandRejected(operation, f"{name} stayed {echo.param_value:g} (asked {value:g})")
        raise CommandRejected(operation, f"{name} not confirmed within {timeout_s:g} s")

    def texts_since(self, prefixes: tuple[str, ...], since_s: float) -> list[str]:
        """Every distinct STATUSTEXT since ``since_s`` starting with one of ``prefixes``, oldest
        first (an autopilot sends several reasons for one refusal in the same instant)."""
        texts: list[str] = []
        for stamp, _severity, text in self.recent_texts:
            if stamp >= since_s and text.startswith(prefixes) and text not in texts:
                texts.append(text)
        return texts

    # --- reader thread -----------------------------------------------------------------------------
    def _read_loop(self) -> None:
        backoff_s = 0.2
        next_heartbeat_s = 0.0
        last_error = ""
        while not self._stop.is_set():
            if self._conn is None:
                try:
                    conn = open_link(self.address, self.system_id, self.component_id)
                except (OSError, ValueError) as exc:
                    if str(exc) != last_error:  # say it once, not at every retry
                        log.warning("cannot open %s (retrying): %s", self.address, exc)
                        last_error = str(exc)
                    self._watchdog(time.monotonic())
                    self._stop.wait(backoff_s)
                    backoff_s = min(backoff_s * 2, 2.0)
                    continue
                with self._send_lock:
                    self._conn = conn
                # A reopened stream link may face a restarted autopilot: redo the link-up work.
                self._reopened = self._ever_connected
                backoff_s = 0.2
                last_error = ""
                log.info("MAVLink link open on %s", self.address)
            now = time.monotonic()
            if now >= next_heartbeat_s:
                self._send_heartbeat()
                next_heartbeat_s = now + 1.0
            try:
                self._drain()
            except (LinkClosed, OSError) as exc:
                log.warning("MAVLink link %s lost: %s", self.address, exc)
                self._close_conn()
                continue
            self._watchdog(time.monotonic())
            conn = self._conn
            if conn is not None:
                conn.select(0.05)

    def _send_heartbeat(self) -> None:
        try:
            self.send(
                self.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                    mavlink.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink.MAV_STATE_ACTIVE,
                )
            )
        except NotConnected as exc:
            log.debug("heartbeat not sent: %s", exc)

    def _drain(self) -> None:
        conn = self._conn
        while conn is not None and (msg := conn.recv_msg()) is not None:
            if msg.get_type() != "BAD_DATA":
                self._handle(msg)

    def _handle(self, msg: Any) -> None:
        now = time.monotonic()
        kind = msg.get_type()
        if not self.identified.is_set() and (kind != "HEARTBEAT" or not self._identify(msg)):
            return
        if msg.get_srcSystem() != self.target_system:
            return
        if kind == "STATUSTEXT":
            self._on_text(msg, now)
        if msg.get_srcComponent() != self.target_component:
            return
        self._check_reboot(msg)
        state = self.decoder.update(msg, now)
        if kind == "HEARTBEAT":
            self._last_heartbeat_s = now
            if not state.connected or self._reopened:
                state = self.decoder.set_connected(True)
                self._link_up("reconnect" if self._ever_connected else "connect")
                self._ever_connected = True
                self._reopened = False
        for hook in self.message_hooks:
            hook(msg)
        self.publish(self.decoder.state)
        with self._waiters_lock:
            waiters = list(self._waiters)
        for match, inbox in waiters:
            if match(msg):
                inbox.put(msg)

    def _identify(self, msg: Any) -> bool:
        if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type in _NOT_AUTOPILOTS:
            return False
        if msg.get_srcSystem() == self.system_id:
            return False
        autopilot = autopilot_of(msg.autopilot)
        if autopilot == "unknown":
            log.error("autopilot type %d at %s is neither PX4 nor ArduPilot", msg.autopilot, self.address)
            return False
        self.target_system = msg.get_srcSystem()
        self.target_component = msg.get_srcComponent()
        self.autopilot = autopilot
        self.decoder.set_autopilot(autopilot)
        if self.on_identified is not None:
            self.on_identified(autopilot)
        self.identified.set()
        log.info(
            "flight controller %s: system %d component %d",
            autopilot,
            self.target_system,
            self.target_component,
        )
        return True

    def _on_text(self, msg: Any, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        text = text.rstrip("\x00").strip()
        self.recent_texts.append((now, msg.severity, text))
        with self._dispatch:
            self._pending_texts.append((msg.severity, text))
            self._dispatch.notify()

    def _check_reboot(self, msg: Any) -> None:
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is None:
            return
        last = self._last_boot_ms
        self._last_boot_ms = boot_ms if last is None else max(last, boot_ms)
        if last is not None and boot_ms + _REBOOT_BACKSTEP_MS < last:
            log.warning(
                "flight controller at %s rebooted (boot time %d -> %d ms)", self.address, last, boot_ms
            )
            self._last_boot_ms = boot_ms
            self.decoder.forget_home()
            self._link_up("reboot")

    def _watchdog(self, now: float) -> None:
        if self.decoder.state.connected and now - self._last_heartbeat_s > self.heartbeat_timeout_s:
            log.warning("no heartbeat from the flight controller for %.1f s", now - self._last_heartbeat_s)
            self.publish(self.decoder.set_connected(False))

    def request_link_up(self, reason: str) -> None:
        """Redo the link-up work (e.g. a driver noticed its streams went quiet)."""
        self._link_up(reason)

    def _link_up(self, reason: str) -> None:
        def run() -> None:
            with self._link_up_lock:
                if self._stop.is_set() or self.on_link_up is None:
                    return
                try:
                    self.on_link_up(reason)
                except Exception:  # link-up work is best effort; the next event retries it
                    log.exception("link-up work (%s) failed", reason)

        threading.Thread(target=run, name=f"mavlink-linkup {reason}", daemon=True).start()
