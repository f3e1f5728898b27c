"""The command core: priority rules, completion tracking and system events (docs/agent.md, docs/reference.md).

:class:`CommandCore` is pure logic over a :class:`~agent.mavlink.driver.FlightController` and a
``publish`` callable; it has no thread and no ROS. One caller (the command worker) feeds it raw
command and heartbeat messages and calls :meth:`CommandCore.tick` about 20 times a second, so all
its state is touched by one thread and no lock is needed.

Priority rules:

* a new command cancels the running one (``cancel``, or ``stop`` for open-ended offboard commands)
  once the flight controller has accepted the new one; a refused command changes nothing;
* goto/move replace a running goto/move (or turn/offboard command); during a takeoff they are
  ``queued`` (last one wins, the earlier queued one gets ``cancel``) and start when the climb reaches
  95 % of its altitude; during a landing or a return to launch they are refused;
* return is always accepted in the air; disarmed on the ground it is refused (there is nowhere to
  return from, and arming a drone for it would be the unsafe answer);
* every command but arm needs the drone armed, and any command needs a connected flight controller.
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from agent.config import AgentConfig
from agent.control import commands as c
from agent.control.link import GroundLink
from agent.control.status import command_status, log_line, system_status
from agent.control.targets import (
    Reference,
    TargetError,
    goto_target,
    position_ned_reference,
    takeoff_reference,
)
from agent.control.tracker import (
    Tracked,
    climbed_enough_for_queued,
    finished,
    in_air,
    landed,
    turn_steps,
)
from agent.mavlink.driver import CommandRejected, DriverError, FlightController, GlobalTarget, NotConnected
from agent.mavlink.vehicle import VehicleState
from agent.protocol import ProtocolError, decode, loads, now_ms, validate_command
from agent.protocol.freshness import staleness
from agent.protocol.schemas import CMD_ID, MAX_MESSAGE_BYTES

log = logging.getLogger("agent.control")

DISCONNECTED = "flight controller disconnected"

#: How late a mode change the agent asked for may show up in the snapshots, seconds.
MODE_LAG_GRACE_S = 3.0

Publish = Callable[[dict[str, Any]], None]


class CommandCore:
    """Executes commands on one drone and reports their progress as status messages."""

    def __init__(
        self,
        drone_id: str,
        config: AgentConfig,
        fc: FlightController,
        publish: Publish,
        clock: Callable[[], float] = time.monotonic,
        *,
        counters: Counter[str] | None = None,
    ):
        self.drone_id = drone_id
        self.config = config
        self.fc = fc
        self._publish = publish
        self._clock = clock
        self.link = GroundLink(config.link_loss_timeout_s, clock)
        #: Debug counters: dropped messages, errors (read by tests and logs); shared with the
        #: envelope checks (agent/auth.py) that run before a message gets here.
        self.counters: Counter[str] = Counter() if counters is None else counters
        self.running: Tracked | None = None
        self.queued: c.Command | None = None
        self._prev: VehicleState | None = None
        #: What the agent last told the autopilot to do: "offboard", "return", "land", "other" or
        #: None. A mode change that does not match is the autopilot's (or the pilot's) own doing.
        self._expected: str | None = None
        self._offboard_seen = False
        self._disarm_requested = False
        self._in_manual = False
        #: Monotonic time the agent last asked for each mode (see _requested_lately).
        self._requested_at: dict[str, float] = {}
        #: The target and heading of the last command that finished, while the drone still holds
        #: them: relative commands start from here (see agent/control/targets.py).
        self._reference: Reference | None = None

    # ------------------------------------------------------------------ inputs

    def handle_raw_command(self, raw: str | bytes) -> None:
        """The body of a verified message from the command topic (agent/auth.py: the ground
        signed it, so it proves the ground is there): filter, validate, execute."""
        self._ground_heard()
        if len(raw) > MAX_MESSAGE_BYTES:
            self.counters["unreadable_command"] += 1
            log.warning("%s - Dropped a %d-byte command: too large", self.drone_id, len(raw))
            return
        try:
            # Plain parse first, to learn whom it is for; the strict checks (NaN...) come after.
            obj = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            self.counters["unreadable_command"] += 1
            log.warning("%s - Dropped an unreadable command: invalid JSON: %s", self.drone_id, exc)
            return
        except RecursionError:  # nested deeper than the parser's stack: far beyond any command
            self.counters["unreadable_command"] += 1
            log.warning("%s - Dropped an unreadable command: nested too deeply", self.drone_id)
            return
        drone = obj.get("droneId") if isinstance(obj, dict) else None
        if not isinstance(drone, str):
            self.counters["unaddressed_command"] += 1
            log.warning("%s - Dropped a command without a droneId: %.200s", self.drone_id, raw)
            return
        if drone != self.drone_id:
            self.counters["other_drone"] += 1
            return
        try:
            loads(raw)
        except ProtocolError as exc:
            self._reject_invalid(obj, exc)
            return
        self.handle_command(obj)

    def handle_command(self, obj: dict[str, Any]) -> None:
        """A command addressed to this drone; bad ones get a ``failure`` status with the reason."""
        try:
            validate_command(obj)
        except ProtocolError as exc:
            self._reject_invalid(obj, exc)
            return
        command = c.parse_command(obj, self.config)
        cfg = self.config
        stale = staleness(obj, now_ms(), ttl_ms=cfg.command_ttl_ms, tolerance_ms=cfg.clock_tolerance_ms)
        if stale is not None:
            self.counters[f"{stale.reason}_command"] += 1
            self._status(command, "failure", reason=stale.reason, detail=stale.detail)
            return
        state = self.fc.state()
        if not state.connected:
            self._fail(command, DISCONNECTED)
            return
        self._execute(command, state)

    def _reject_invalid(self, obj: dict[str, Any], exc: ProtocolError) -> None:
        self.counters["invalid_command"] += 1
        name = obj.get("cmd")
        name = name if isinstance(name, str) and 0 < len(name) <= 64 else "unknown"
        self._emit(command_status(self.drone_id, name, "failure", _echo_cmd_id(obj), reason=str(exc)))

    def handle_raw_heartbeat(self, raw: str | bytes) -> None:
        """The body of a verified message from the ground heartbeat topic."""
        try:
            decode("heartbeat", raw)
        except ProtocolError as exc:
            self.counters["invalid_heartbeat"] += 1
            log.debug("%s - Ignored an invalid ground heartbeat: %s", self.drone_id, exc)
            return
        self._ground_heard()

    def _ground_heard(self) -> None:
        restored_after = self.link.heard()
        if restored_after is not None:
            log.warning(
                "%s - Ground link restored after %.1f s of silence; not resuming anything",
                self.drone_id,
                restored_after,
            )

    # ------------------------------------------------------------------ execution

    def _execute(self, cmd: c.Command, state: VehicleState) -> None:
        if isinstance(cmd, c.Arm):
            if state.armed or self._call(cmd, self.fc.arm):
                self._success(cmd)
            return
        if isinstance(cmd, c.Disarm):
            self._disarm(cmd, state)
            return
        if not state.armed:
            reason = "disarmed on the ground" if isinstance(cmd, c.Return) else "disarmed"
            self._fail(cmd, reason)
            return
        if isinstance(cmd, c.Takeoff):
            if self._call(cmd, self.fc.takeoff, cmd.relative_alt_m):
                reference = takeoff_reference(state, self._reference, cmd.relative_alt_m)
                tracked = Tracked(cmd, target_relative_alt_m=cmd.relative_alt_m, reference=reference)
                self._replace_running(tracked, "other")
                self._status(cmd, "start", altitude=cmd.relative_alt_m)
        elif isinstance(cmd, c.Land):
            if self._call(cmd, self.fc.land):
                self._drop_queued()
                self._replace_running(Tracked(cmd), "land")
                self._status(cmd, "start")
        elif isinstance(cmd, c.Return):
            if self._call(cmd, self.fc.return_to_launch, cmd.min_relative_alt_m):
                self._drop_queued()
                self._replace_running(Tracked(cmd), "return")
                self._status(cmd, "start", altitude=cmd.min_relative_alt_m)
        elif isinstance(cmd, c.Goto | c.Move):
            self._goto_or_queue(cmd, state)
        elif isinstance(cmd, c.Turn):
            self._start_turn(cmd, state)
        elif isinstance(cmd, c.Cancel):
            if self._call(cmd, self.fc.hold):
                self._drop_queued()
                self._replace_running(None, "other")
                self._success(cmd)
        elif isinstance(cmd, c.StartOffboard):
            if self._call(cmd, self.fc.start_offboard, None):
                self._drop_queued()
                self._replace_running(None, "offboard")
                self._success(cmd)
        elif isinstance(cmd, c.StopOffboard):
            if self._call(cmd, self.fc.stop_offboard):
                self._drop_queued()
                self._replace_running(None, "other")
                self._success(cmd)
        elif isinstance(cmd, c.OffboardSetpoint):
            self._offboard(cmd, state)

    def _disarm(self, cmd: c.Command, state: VehicleState) -> None:
        if not state.armed:
            self._success(cmd)
            return
        self._disarm_requested = True
        if self._call(cmd, self.fc.disarm):
            self._success(cmd)
        else:
            self._disarm_requested = False

    def _goto_or_queue(self, cmd: c.Goto | c.Move, state: VehicleState) -> None:
        # The running command, or what the autopilot is doing on its own (an automatic return
        # sets _expected too). Not the snapshot's mode: right after a cancel it may still read
        # "land" for one heartbeat.
        doing = self.running.name if self.running else self._expected
        if doing == "land":
            self._fail(cmd, "refused while landing")
            return
        if doing == "return":
            self._fail(cmd, "refused while returning to launch")
            return
        if self.running is not None and self.running.name == "takeoff":
            if not climbed_enough_for_queued(self.running, state):
                if self.queued is not None:
                    self._status(self.queued, "cancel", reason="replaced by a newer queued command")
                self.queued = cmd
                self._status(cmd, "queued")
                return
            self._finish_running()
        self._start_goto(cmd, state)

    def _start_goto(self, cmd: c.Goto | c.Move, state: VehicleState) -> None:
        """Fly a goto or move (refused when it cannot be aimed, see targets.goto_target)."""
        try:
            target, yaw = goto_target(cmd, state, self._reference)
        except TargetError as exc:
            self._fail(cmd, str(exc))
            return
        goal = GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m, yaw, cmd.speed_mps)
        if self._call(cmd, self.fc.goto, goal):
            tracked = Tracked(cmd, target=target, reference=Reference(target, yaw))
            self._replace_running(tracked, "other")
            self._status(cmd, "start", coords=tracked.coords)

    def _start_turn(self, cmd: c.Turn, state: VehicleState) -> None:
        """Turn by ``cmd.by_deg`` in steps the autopilot cannot take the short way round."""
        reference = self._reference
        start = state.heading_deg if reference is None else reference.heading_deg
        steps = turn_steps(start, cmd.by_deg)
        if self._call(cmd, self.fc.set_heading, steps[0], cmd.by_deg >= 0):
            self._drop_queued()
            held = Reference(None if reference is None else reference.position, steps[-1])
            tracked = Tracked(cmd, target_heading_deg=steps[-1], turn_steps=steps, reference=held)
            self._replace_running(tracked, "other")
            self._status(cmd, "start")

    def _advance_turn(self, running: Tracked, state: VehicleState) -> None:
        """Send a turn's next step once the current one is nearly reached."""
        heading = running.next_turn_step(state)
        if heading is None:
            return
        assert isinstance(running.command, c.Turn)
        try:
            self.fc.set_heading(heading, running.command.by_deg >= 0)
        except DriverError as exc:
            reason = failure_reason(exc)
            log.error("%s - Turn step to %.1f deg refused: %s", self.drone_id, heading, reason)
            self._interrupt(f"turn step refused: {reason}")
            return
        running.turn_step += 1

    def _offboard(self, cmd: c.OffboardSetpoint, state: VehicleState) -> None:
        """Send a setpoint, starting offboard first when it is not active."""
        active = self._expected == "offboard" and state.flight_mode == "offboard"
        call = self.fc.set_setpoint if active else self.fc.start_offboard
        if not self._call(cmd, call, cmd.setpoint):
            return
        tracked = Tracked(cmd)
        if cmd.setpoint.kind == "position_ned":
            tracked.reference = position_ned_reference(cmd.setpoint, state)
            tracked.target = None if tracked.reference is None else tracked.reference.position
        self._drop_queued()
        self._replace_running(tracked, "offboard")
        self._status(cmd, "start", coords=tracked.coords)

    def _call(self, cmd: c.Command, method: Callable[..., None], *args: Any) -> bool:
        """Call the flight controller; a refusal becomes the command's ``failure`` status."""
        try:
            method(*args)
        except DriverError as exc:
            self._fail(cmd, failure_reason(exc))
            return False
        return True

    # ------------------------------------------------------------------ running command

    def _replace_running(self, tracked: Tracked | None, expected: str) -> None:
        """The flight controller accepted a new command: the old one is over, and so is what the
        drone held (the new command's own reference applies once it finishes)."""
        self._end_running()
        self.running = tracked
        self._reference = None
        self._set_expected(expected)

    def _set_expected(self, expected: str | None) -> None:
        if expected != self._expected:
            self._offboard_seen = False
        self._expected = expected
        if expected is not None:
            self._requested_at[expected] = self._clock()

    def _requested_lately(self, expected: str) -> bool:
        """The agent asked for this mode moments ago: a snapshot showing it now is that request
        arriving late (heartbeats lag commands), not the autopilot acting on its own."""
        at = self._requested_at.get(expected)
        return at is not None and self._clock() - at < MODE_LAG_GRACE_S

    def _end_running(self, reason: str | None = None) -> None:
        if self.running is not None:
            running, self.running = self.running, None
            self._status(running.command, running.interrupted_state, reason=reason, target=running)

    def _finish_running(self) -> None:
        if self.running is not None:
            running, self.running = self.running, None
            self._reference = running.reference
            self._status(running.command, "finish", target=running)

    def _drop_queued(self, reason: str | None = None) -> None:
        if self.queued is not None:
            queued, self.queued = self.queued, None
            self._status(queued, "cancel", reason=reason)

    def _interrupt(self, reason: str) -> None:
        """An event the agent did not ask for ended whatever was running or queued, and whatever
        the drone held."""
        self._drop_queued(reason)
        self._end_running(reason)
        self._reference = None

    # ------------------------------------------------------------------ tracker

    def tick(self) -> None:
        """Compare the latest snapshot with the previous one: system events, completion, the
        queued goto, the ground link."""
        state = self.fc.state()
        prev, self._prev = self._prev, state
        # A reboot can be quicker than the heartbeat watchdog: a new link session while we were
        # connected is a disconnect followed by a connect all the same.
        rebooted = prev is not None and prev.connected and state.link_sessions != prev.link_sessions
        if not state.connected or rebooted:
            if prev is not None and prev.connected:
                self._system("disconnect")
                self._interrupt(DISCONNECTED)
                self._reset_expectations()
            if not state.connected:
                return
        if prev is None or not prev.connected or rebooted:
            self._system("connect")
            self._reset_expectations()
            prev = state  # no transitions across a (re)connection: an FC reboot is not a mode change
        self._system_events(prev, state)
        self._track(state)
        self._check_link(state)

    def _reset_expectations(self) -> None:
        self._set_expected(None)
        self._reference = None
        self._disarm_requested = False
        self._in_manual = False

    def _system_events(self, prev: VehicleState, state: VehicleState) -> None:
        if prev.armed and not state.armed:
            self._reference = None
            if not self._disarm_requested:
                self._system("disarm")
            self._disarm_requested = False
        if state.manual and not prev.manual:
            # Only a change counts: ArduPilot boots in STABILIZE before the agent ever flies it.
            self._in_manual = True
            self._system("start_manual")
            self._interrupt("manual control")
            self._set_expected(None)
        elif self._in_manual and not state.manual:
            self._in_manual = False
            self._system("stop_manual")
        mode, was = state.flight_mode, prev.flight_mode
        if (
            mode == "return_to_launch"
            and was != mode
            and self._expected != "return"
            and not self._requested_lately("return")
        ):
            self._system("return")
            if self.running is None or self.running.name != "return":
                self._interrupt("automatic return to launch")
            self._set_expected("return")
        if mode == "land" and was != mode and self._expected != "land" and not self._requested_lately("land"):
            log.warning("%s - The autopilot started landing on its own", self.drone_id)
            if self.running is None or not self.running.ends_on_landing:
                self._interrupt("automatic landing")
            self._set_expected("land")
        if self._expected == "offboard":
            if mode == "offboard":
                self._offboard_seen = True
            elif self._offboard_seen:
                self._system("stop_offboard")
                self._interrupt("offboard stopped by the autopilot")
                self._set_expected(None)

    def _track(self, state: VehicleState) -> None:
        if self._expected in ("land", "return") and landed(state):
            self._set_expected(None)  # down: a later goto is no longer "during a landing"
        running = self.running
        if running is not None and running.turn_steps and state.armed:
            self._advance_turn(running, state)
        running = self.running
        if running is not None:
            if finished(running, state, self.config.acceptance_radius_m, self._clock()):
                self._finish_running()
            elif not state.armed:
                self._interrupt("disarmed")
            elif (
                running.name == "takeoff"
                and self.queued is not None
                and climbed_enough_for_queued(running, state)
            ):
                self._finish_running()
        if self.running is None and self.queued is not None:
            queued, self.queued = self.queued, None
            assert isinstance(queued, c.Goto | c.Move)
            self._start_goto(queued, state)

    def _check_link(self, state: VehicleState) -> None:
        if not self.link.check(in_air(state) and not state.manual):
            return
        action = self.config.link_loss_action
        silence = self.link.silence_s() or 0.0
        log.warning("%s - No ground message for %.1f s: %s", self.drone_id, silence, action)
        self._system("link_loss", action=action)
        mode = state.flight_mode
        if mode == "land" or (action != "land" and mode == "return_to_launch"):
            log.warning("%s - Already %s: link-loss action not needed", self.drone_id, mode)
            return
        self._interrupt("ground link lost")
        calls: dict[str, tuple[Callable[..., None], tuple[Any, ...], str]] = {
            "hold": (self.fc.hold, (), "other"),
            "return": (self.fc.return_to_launch, (self.config.return_altitude_m,), "return"),
            "land": (self.fc.land, (), "land"),
        }
        method, args, expected = calls[action]
        try:
            method(*args)
        except DriverError as exc:
            log.error("%s - Link-loss action %s failed: %s", self.drone_id, action, exc)
            return
        self._set_expected(expected)

    # ------------------------------------------------------------------ output

    def _status(self, cmd: c.Command, state: str, target: Tracked | None = None, **extra: Any) -> None:
        message = command_status(self.drone_id, cmd.name, state, cmd.cmd_id, **extra)
        self._emit(message, target.coords if target else None)

    def _success(self, cmd: c.Command) -> None:
        self._status(cmd, "success")

    def _fail(self, cmd: c.Command, reason: str) -> None:
        self._status(cmd, "failure", reason=reason)

    def _system(self, state: str, **extra: Any) -> None:
        self._emit(system_status(self.drone_id, state, **extra))

    def _emit(self, message: dict[str, Any], target: dict[str, float] | None = None) -> None:
        level = (
            logging.WARNING if message["state"] in ("failure", "disconnect", "link_loss") else logging.INFO
        )
        log.log(level, "%s", log_line(message, target))
        self._publish(message)


def failure_reason(exc: DriverError) -> str:
    """What a refused flight-controller call says in a status's ``reason``."""
    if isinstance(exc, CommandRejected):
        return exc.reason
    if isinstance(exc, NotConnected):
        return DISCONNECTED
    return str(exc) or type(exc).__name__


def _echo_cmd_id(obj: dict[str, Any]) -> str | None:
    """The ``cmdId`` of an invalid command, when it is itself valid enough to echo."""
    cmd_id = obj.get("cmdId")
    if isinstance(cmd_id, str) and CMD_ID["minLength"] <= len(cmd_id) <= CMD_ID["maxLength"]:
        return cmd_id
    return None
