"""Running one mission: the sandbox process, its requests, the control, the end (``run_mission``).

The supervisor starts the sandbox, reads its messages on a thread of its own, and on the calling
thread follows the :class:`MissionControl` (cancel, pause, resume, the fleet's requests to end),
the wall-clock limit and the sandbox's health, calling the heartbeat hook about every second. The
run ends at the first verdict; then, in this order: the sandbox is told to stop and killed if it does
not within the grace period, requests still waiting are cancelled, plugins stop, every drone still
held gets ``on_end`` (unless the mission finished), every drone is released, the final status is
recorded and the outcome returned.
"""

from __future__ import annotations

import logging
import signal
import threading
import time

import psutil

from fleet.client import FleetClient
from missions.engine.api import (
    Cause,
    ControlEvent,
    MissionControl,
    MissionSpec,
    MissionStatus,
    Outcome,
    Recorder,
)
from missions.engine.holdings import Slot
from missions.engine.on_end import apply_on_end
from missions.engine.requests import RequestHandler, Violation
from missions.engine.session import SafeRecorder, Session, now_ms
from missions.sandbox import child, protocol
from missions.sandbox.process import SandboxProcess, start_sandbox
from plugins.registry import PluginRegistry

log = logging.getLogger("missions.engine")

HEARTBEAT_S = 1.0
TICK_S = 0.1
#: Requests the sandbox may have waiting at once beyond one per subroutine.
SPARE_REQUESTS = 8


def run(
    spec: MissionSpec,
    fleet: FleetClient,
    recorder: Recorder,
    control: MissionControl,
    plugins: PluginRegistry,
) -> Outcome:
    safe = SafeRecorder(recorder)
    session = Session(spec, fleet, safe, plugins, on_verdict=control.wake)
    supervisor = Supervisor(session, control)
    try:
        return supervisor.run()
    except Exception as exc:  # an engine bug: end the mission safely, never raise to the worker
        log.exception("mission %s: the engine failed", spec.mission_id)
        session.conclude(Cause.UNEXPECTED, f"engine error: {type(exc).__name__}: {exc}", None)
        return supervisor.finish()


class Supervisor:
    def __init__(self, session: Session, control: MissionControl):
        self.session = session
        self.control = control
        self.box: SandboxProcess | None = None
        self.requests = RequestHandler(
            session, self._send, session.spec.limits.max_subroutines + SPARE_REQUESTS
        )
        self._reader_done = threading.Event()
        self._cpu_s = 0.0
        self._finished: Outcome | None = None

    def _send(self, message: dict) -> None:
        if self.box is not None:
            self.box.send(message)

    def run(self) -> Outcome:
        spec, session = self.session.spec, self.session
        session.recorder.status(MissionStatus.RUNNING, at_ms=now_ms())
        self.box = start_sandbox({"source": spec.source, "limits": spec.limits.to_dict()})
        threading.Thread(target=self._read, name=f"mission-{spec.mission_id}-pipe", daemon=True).start()
        started = time.monotonic()
        next_beat = started
        while not session.ending.is_set():
            event = self.control.next_event(TICK_S)
            if event is not None:
                self._control(event)
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + HEARTBEAT_S
                self._heartbeat()
                self._sample_cpu()
            if now - started > spec.limits.wall_s:
                session.conclude(
                    Cause.WALL_LIMIT, f"the mission ran for more than {spec.limits.wall_s:g} s", None
                )
            if self._reader_done.is_set() and not session.ending.is_set():
                self._sandbox_gone()
        return self.finish()

    # -- the pipe ------------------------------------------------------------------------------
    def _read(self) -> None:
        assert self.box is not None
        try:
            while (message := self.box.read()) is not None:
                self.requests.handle(message)
        except (protocol.ProtocolViolation, Violation) as exc:
            self.session.conclude(Cause.SECURITY, f"the sandbox broke the protocol: {exc}", None)
        except Exception as exc:
            log.exception("mission %s: reading the sandbox failed", self.session.spec.mission_id)
            self.session.conclude(Cause.UNEXPECTED, f"engine error reading the sandbox: {exc}", None)
        finally:
            self._reader_done.set()

    def _sandbox_gone(self) -> None:
        """The sandbox closed its pipe without a verdict: why it died, as a cause."""
        assert self.box is not None
        code = self.box.wait(2.0)
        limits = self.session.spec.limits
        if code == -signal.SIGXCPU or (code == -signal.SIGKILL and self._cpu_s >= limits.cpu_s - 1.5):
            cause, detail = Cause.CPU_LIMIT, f"the mission used its {limits.cpu_s:g} CPU seconds"
        elif code == child.EXIT_MEMORY:
            cause, detail = Cause.MEMORY_LIMIT, f"the mission used its {limits.memory_mb} MiB of memory"
        else:
            how = (
                f"died of {signal.Signals(-code).name}"
                if code is not None and code < 0
                else f"exited ({code})"
            )
            cause, detail = Cause.UNEXPECTED, f"the sandbox process {how}"
            log.error(
                "mission %s: %s; its stderr:\n%s",
                self.session.spec.mission_id,
                detail,
                self.box.stderr_tail(),
            )
        self.session.conclude(cause, detail, None)

    def _sample_cpu(self) -> None:
        if self.box is None:
            return
        try:
            times = psutil.Process(self.box.pid).cpu_times()
            self._cpu_s = times.user + times.system
        except psutil.Error:
            pass  # gone: _sandbox_gone uses the last sample

    def _heartbeat(self) -> None:
        try:
            self.control.heartbeat()
        except Exception:
            log.exception("mission %s: the heartbeat hook failed", self.session.spec.mission_id)

    # -- control -------------------------------------------------------------------------------
    def _control(self, event: ControlEvent) -> None:
        session = self.session
        if event.kind == "cancel":
            reason = event.reason or "user"
            try:
                cause, detail = Cause(reason), None
            except ValueError:
                cause, detail = Cause.USER, reason
            session.conclude(cause, detail, None)
        elif event.kind == "pause":
            if session.pause.set(True):
                held = session.executor.interrupt_all()
                session.log("paused" + (f": {', '.join(held)} holding" if held else ""))
        elif event.kind == "resume":
            if session.pause.set(False):
                session.log("resumed")
        elif event.kind == "end":
            self._end_requested(event)

    def _end_requested(self, event: ControlEvent) -> None:
        session = self.session
        assert event.cause is not None and event.drone_id is not None
        slot = session.holdings.holds(event.drone_id)
        if slot is None:
            session.log(
                f"{event.drone_id}: {event.cause.message} ({event.detail}); the mission no longer holds it"
            )
        elif event.cause is Cause.SENSOR and not _asked_for(slot, event.sensor):
            asked = "its sensors" if event.sensor is None else f"its {event.sensor} sensor"
            session.log(f"{event.drone_id}: {event.detail}; the mission did not ask for {asked} and goes on")
        else:
            session.conclude(event.cause, f"{event.drone_id}: {event.detail}", None)

    # -- the end -------------------------------------------------------------------------------
    def finish(self) -> Outcome:
        if self._finished is not None:
            return self._finished
        session = self.session
        verdict = session.verdict or Outcome(MissionStatus.FAILED, Cause.UNEXPECTED, "no verdict", None)
        self._stop_sandbox()
        self.requests.cancel_all()
        self.requests.flush_trace(force=True)
        session.plugins.stop_all()
        held = session.holdings.active()
        if held and verdict.status is not MissionStatus.FINISHED:
            apply_on_end(session.spec.on_end, held, session.fleet, session.spec.mission_id, session.log)
        problems = session.assigner.release(held)
        session.holdings.release_all()
        if problems:
            session.log(f"could not release: {'; '.join(problems)}")
        skipped = self.requests.trace_coalesced + self.requests.trace_dropped
        if skipped:
            session.log(
                f"trace: {skipped} steps over the rate limit were not recorded "
                "(each subroutine's latest step was)"
            )
        session.recorder.status(
            verdict.status, at_ms=now_ms(), cause=verdict.cause, detail=verdict.detail, line=verdict.line
        )
        self._finished = verdict
        return verdict

    def _stop_sandbox(self) -> None:
        box = self.box
        if box is None:
            return
        if not self.requests.done.is_set() and box.alive():
            box.send({"t": "stop"})
            self.requests.done.wait(self.session.spec.limits.stop_grace_s)
        box.close_input()  # the child exits when it reads the end of its input
        box.wait(0.2)
        box.kill()  # if it did not; reaps it and closes the pipes either way
        self._reader_done.wait(1.0)


def _asked_for(slot: Slot, sensor: str | None) -> bool:
    """Whether the mission asked for the drone by its sensors (by this one, when it is named)."""
    return slot.kind == "sensors" and (sensor is None or sensor in slot.sensors)
