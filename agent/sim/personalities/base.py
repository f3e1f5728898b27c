"""What PX4 and ArduPilot share: message dispatch, stream requests, parameters, arming checks.

A personality turns decoded MAVLink into flight tasks on its :class:`~agent.sim.vehicle.Vehicle`
and answers with the firmware's COMMAND_ACK results. Subclasses provide modes, command handlers,
default streams and timers; see ``px4.py`` and ``ardupilot.py`` for where each behaviour comes from.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import telemetry
from agent.sim.message_answers import Answers
from agent.sim.params import Param, ParamStore
from agent.sim.personalities.mission_support import MissionSupport
from agent.sim.streams import StreamTable
from agent.sim.vehicle import Vehicle

M = mavlink
ACCEPTED = M.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = M.MAV_RESULT_DENIED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
FAILED = M.MAV_RESULT_FAILED
FORCE_MAGIC = 21196
#: COMMAND_INT x and y both INT32_MAX: "not given" (MAVLink's convention), decoded as NaN.
INT32_MAX = 0x7FFFFFFF


class Command:
    """COMMAND_LONG and COMMAND_INT in one shape: params 1-7 as floats, x/y as degrees (NaN when
    a COMMAND_INT leaves them unset). ``raw_xy`` keeps COMMAND_INT's integers."""

    __slots__ = ("command", "frame", "is_int", "p", "raw_xy")

    def __init__(self, msg) -> None:
        self.command = msg.command
        if msg.get_type() == "COMMAND_INT":
            self.is_int = True
            self.frame = msg.frame
            self.raw_xy: tuple[int, int] | None = (msg.x, msg.y)
            unset = msg.x == INT32_MAX and msg.y == INT32_MAX
            x, y = (math.nan, math.nan) if unset else (msg.x / 1e7, msg.y / 1e7)
            self.p = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        else:
            self.is_int = False
            self.frame = M.MAV_FRAME_GLOBAL
            self.raw_xy = None
            self.p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)


def finite(x: float) -> bool:
    return isinstance(x, float | int) and math.isfinite(x)


class Personality:
    AUTOPILOT = M.MAV_AUTOPILOT_GENERIC
    NAME = "generic"
    #: msg id -> Hz at boot.
    STREAMS: dict[int, float] = {}
    #: The firmware's parameters, their defaults and types.
    PARAMS: tuple[Param, ...] = ()
    #: Integer parameters travel bytewise in PARAM_VALUE (PX4) rather than converted (ArduPilot).
    PARAM_BYTEWISE = False
    #: The firmware's answers to housekeeping commands and its mission support.
    ANSWERS: type[Answers] = Answers
    MISSION_SUPPORT: type[MissionSupport] = MissionSupport
    #: Sim seconds after boot before the estimator has a position and pre-arm checks can pass, as
    #: observed on the firmware's SITL; a vehicle's ``ready_after_s`` overrides it.
    READY_S = 35.0
    #: GLOBAL_POSITION_INT without an estimate: sent with zero lat/lon (True) or not at all.
    ZERO_POSITION_WITHOUT_ESTIMATE = False

    def __init__(self, vehicle: Vehicle, param_overrides: dict[str, float]):
        self.v = vehicle
        vehicle.personality = self
        ready = vehicle.cfg.ready_after_s
        self.ready_s = self.READY_S if ready is None else ready
        self.param_store = ParamStore(self.PARAMS, self.PARAM_BYTEWISE, param_overrides)
        #: name -> value, in declaration order; written only through PARAM_SET or ``param_store``.
        self.params = self.param_store.values
        self.answers = self.ANSWERS(self)
        self.mission = self.MISSION_SUPPORT(self)
        self.streams = StreamTable(self.STREAMS, phase_s=(vehicle.index * 0.0137))
        self._due: list[int] = []
        self.configure_vehicle()
        self.boot()

    # --- to override --------------------------------------------------------------------------
    def configure_vehicle(self) -> None:
        """Apply the firmware's speed and rate limits to the vehicle."""

    def boot(self) -> None:
        """State right after power-on (also after a reboot fault)."""
        self.streams.reset(self.v.now)
        #: The estimator set its global origin, and home with it, at its first position after boot.
        self.origin_set = False
        self.mission.boot()

    def heartbeat_fields(self) -> tuple[int, int, int]:
        raise NotImplementedError

    def mode_name(self) -> str:
        raise NotImplementedError

    def handle_command(self, cmd: Command, src: tuple[int, int]) -> int | None:
        return UNSUPPORTED

    def handle_other(self, msg) -> None:
        """Setpoints and legacy messages; unknown messages are ignored like the firmware does."""

    def tick(self) -> None:
        """Timers: auto-disarm, setpoint timeouts, fault expiry."""

    def on_touchdown(self) -> None: ...

    def on_takeoff_done(self) -> None: ...

    def rc_takeover(self, active: bool) -> None:
        """The pilot's RC takes over (``active``) or hands back."""

    def send_position_target(self) -> None: ...

    def send_autopilot_version(self) -> None:
        raise NotImplementedError

    def arm_refusals(self) -> list[str]:
        """The firmware's words for every reason an arm would be refused now (empty: it would not)."""
        raise NotImplementedError

    def on_origin_set(self) -> None:
        """The estimator just set its origin and home (ArduPilot announces them)."""

    def in_mission(self) -> bool:
        """In the firmware's mission mode (PX4 AUTO.MISSION, Copter AUTO)."""
        return False

    def fence_present(self) -> bool:
        """SYS_STATUS reports a geofence (never breached in the simulator)."""
        return False

    def fence_enabled(self) -> bool:
        return False

    #: RC_CHANNELS are sent without a pilot on the sticks (ArduPilot SITL's simulated RC).
    RC_ALWAYS = False

    # --- shared -------------------------------------------------------------------------------
    def ready(self) -> bool:
        """The estimator has converged since the last boot (``ready_s`` passed)."""
        return self.v.now - self.v.boot_time >= self.ready_s

    def has_position(self) -> bool:
        """A global position estimate exists: the estimator converged and GPS has a fix."""
        return self.ready() and self.v.gps_ok

    def failing_checks(self) -> list[str]:
        """What would refuse an arm, as check names: ``not_ready`` while the estimator converges,
        then the vehicle's failed health checks (``gps``, ``accel`` ...)."""
        checks = [] if self.ready() else ["not_ready"]
        return checks + self.v.failed_checks()

    def update_origin(self) -> None:
        """Set the origin and home at the first position estimate after boot."""
        if not self.origin_set and self.has_position():
            self.origin_set = True
            self.on_origin_set()

    def text(self, severity: int, text: str) -> None:
        self.v.mav.statustext_send(severity, text.encode()[:50])

    def ack(self, command: int, result: int, src: tuple[int, int]) -> None:
        self.v.mav.command_ack_send(command, result, 0, 0, src[0], src[1])

    def send_stream(self, now: float) -> None:
        due = self._due
        self.streams.collect_due(now, due)
        if due:
            v = self.v
            senders = telemetry.SENDERS
            for msg_id in due:
                senders[msg_id](v)
            due.clear()

    def handle(self, msg) -> None:
        mtype = msg.get_type()
        if mtype in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system not in (0, self.v.sysid):
                return
            cmd = Command(msg)
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            result = self.answers.command(cmd, src)
            if result is None:
                result = self.handle_command(cmd, src)
            if result is not None and result >= 0:
                self.ack(cmd.command, result, src)
        elif mtype in ("PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET"):
            if msg.target_system in (0, self.v.sysid):
                self._param_message(mtype, msg)
        elif self.mission.handles(mtype):
            self.mission.handle(msg)
        elif mtype == "TIMESYNC":
            if getattr(msg, "target_system", 0) in (0, self.v.sysid):
                self.answers.timesync(msg)
        elif mtype != "HEARTBEAT":
            self.handle_other(msg)

    def on_param_set(self, name: str) -> None: ...

    def _param_message(self, mtype: str, msg) -> None:
        """PARAM_REQUEST_READ (by index, else by name), PARAM_REQUEST_LIST, PARAM_SET (echoed with
        the value as stored; ignored as the firmware ignores it, see :mod:`agent.sim.params`)."""
        store = self.param_store
        if mtype == "PARAM_REQUEST_LIST":
            for i, name in enumerate(store.names):
                self._param_value(name, i)
            return
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        if mtype == "PARAM_REQUEST_READ":
            if 0 <= msg.param_index < len(store.names):
                self._param_value(store.names[msg.param_index], msg.param_index)
            elif name in store.types:
                self._param_value(name, store.index(name))
            return
        value = store.decode_set(name, msg.param_value, msg.param_type)
        if value is None:
            return
        store.set_value(name, value)
        self.on_param_set(name)
        self._param_value(name, store.index(name))

    def _param_value(self, name: str, index: int) -> None:
        store = self.param_store
        self.v.mav.param_value_send(
            name.encode(), store.wire_value(name), store.types[name], len(store.names), index
        )

    def forget_setpoints(self) -> None:
        self.v.last_setpoint_at = -math.inf
