"""The mission's side of the sandbox: subroutines, requests to the supervisor, stop, log and trace.

One :class:`Runtime` per sandbox process. Mission code runs in subroutines (threads); a DSL call
that needs the fleet is a request over the pipe (:meth:`Runtime.call`), answered by the supervisor
while other subroutines go on. A subroutine is stopped (``stop(h)``, or the whole mission when one
fails or the supervisor says ``stop``) at its next statement (the ``_trace_`` hook) or at once if it
waits: on a request (the supervisor is told to cancel it), a sleep, a channel, another subroutine.
"""

from __future__ import annotations

import itertools
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, BinaryIO

from missions.dsl.errors import LogLimit, MissionFailure, MissionStopped, SubroutineLimit, set_failure_hook
from missions.sandbox import protocol
from missions.sandbox.policy import FILENAME
from missions.sandbox.throttle import TraceThrottle

#: How often a blocked channel read or ``wait(h)`` looks for a stop, seconds.
POLL_S = 0.05
TRACE_FLUSH_S = 0.1


def now_ms() -> int:
    return time.time_ns() // 1_000_000


def mission_line(frame: Any) -> int | None:
    """The line of the innermost mission-code frame at or above ``frame``."""
    while frame is not None:
        if frame.f_code.co_filename == FILENAME:
            return frame.f_lineno
        frame = frame.f_back
    return None


def traceback_line(tb: Any) -> int | None:
    """The line of the innermost mission-code frame of a traceback."""
    line = None
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == FILENAME:
            line = tb.tb_lineno
        tb = tb.tb_next
    return line


class Subroutine:
    __slots__ = ("done", "error", "line", "name", "result", "stopped", "stopping", "waiting")

    def __init__(self, name: str):
        self.name = name
        self.line: int | None = None
        self.stopping = threading.Event()
        #: ``stopping`` as a plain flag, for the check before every statement (a method call less).
        self.stopped = False
        self.done = threading.Event()
        #: The event of the request this subroutine waits on, so a stop can wake it.
        self.waiting: threading.Event | None = None
        self.result: Any = None
        self.error: BaseException | None = None

    def stop(self) -> None:
        self.stopped = True
        self.stopping.set()
        waiting = self.waiting
        if waiting is not None:
            waiting.set()


class Handle:
    """What ``run`` returns: ``h.running``, ``h.finished``, ``h.name``, ``h.result`` (the function's
    return value once it finished)."""

    __slots__ = ("_sub",)

    def __init__(self, sub: Subroutine):
        self._sub = sub

    @property
    def name(self) -> str:
        return self._sub.name

    @property
    def running(self) -> bool:
        return not self._sub.done.is_set()

    @property
    def finished(self) -> bool:
        return self._sub.done.is_set()

    @property
    def result(self) -> Any:
        return self._sub.result

    def __repr__(self) -> str:
        return f"<subroutine {self.name} {'running' if self.running else 'finished'}>"


class _Call:
    __slots__ = ("detail", "event", "ok", "value")

    def __init__(self) -> None:
        self.event = threading.Event()
        self.ok: bool | None = None
        self.value: Any = None
        self.detail: tuple[str, str] | None = None


class Runtime:
    def __init__(self, rfile: BinaryIO, wfile: BinaryIO, limits: dict[str, Any]):
        self._rfile, self._wfile = rfile, wfile
        self._wlock = threading.Lock()
        self._ids = itertools.count(1)
        self._calls: dict[int, _Call] = {}
        self._lock = threading.Lock()
        self._alive: set[Subroutine] = set()
        self._names = itertools.count(1)
        self._local = threading.local()
        self._stopping = threading.Event()
        self._failed = False
        self._max_subroutines = int(limits["max_subroutines"])
        self._memory_mb = int(limits["memory_mb"])
        self._log_max = self._log_left = int(limits["max_log_bytes"])
        self._trace = TraceThrottle(float(limits["trace_rate"]))
        set_failure_hook(self._on_failure)

    # -- the pipe ------------------------------------------------------------------------------
    def send(self, message: dict[str, Any]) -> None:
        with self._wlock:
            protocol.write_frame(self._wfile, message)

    def serve(self) -> None:
        """Read the supervisor's frames until the pipe closes (the main thread's loop)."""
        while True:
            message = protocol.read_frame(
                self._rfile, protocol.MAX_SUPERVISOR_FRAME, protocol.SUPERVISOR_MESSAGES
            )
            if message is None:
                return
            if message["t"] == "reply":
                self._reply(message)
            elif message["t"] == "stop":
                self.stop_all()

    def _reply(self, message: dict[str, Any]) -> None:
        with self._lock:
            call = self._calls.pop(message.get("id"), None)  # type: ignore[arg-type]
        if call is None:
            return  # answer to a request whose caller was stopped meanwhile
        call.ok = bool(message.get("ok"))
        call.value = message.get("value")
        if not call.ok:
            call.detail = (str(message.get("cause", "unexpected")), str(message.get("detail", "")))
        call.event.set()

    def call(self, op: str, **args: Any) -> Any:
        """Ask the supervisor; blocks this subroutine until the answer (or until it is stopped).
        A refusal raises the :class:`MissionFailure` with the cause the supervisor gave."""
        sub = self.current()
        self.check_stop(sub)
        call = _Call()
        with self._wlock:  # ids go out in increasing order: the supervisor refuses any other
            call_id = next(self._ids)
            with self._lock:
                self._calls[call_id] = call
            message = {"t": "call", "id": call_id, "op": op, "args": args, "sub": sub.name, "line": sub.line}
            protocol.write_frame(self._wfile, message)
        sub.waiting = call.event
        try:
            if not sub.stopping.is_set():
                call.event.wait()
        finally:
            sub.waiting = None
        if call.ok is None:  # woken by a stop
            with self._lock:
                self._calls.pop(call_id, None)
            self.send({"t": "cancel", "id": call_id})
            raise MissionStopped
        if not call.ok:
            assert call.detail is not None
            cause, detail = call.detail
            raise MissionFailure(detail, cause=cause)
        return call.value

    # -- stopping and failing ------------------------------------------------------------------
    def current(self) -> Subroutine:
        sub = getattr(self._local, "sub", None)
        if sub is None:
            raise RuntimeError("DSL call outside a subroutine")
        return sub

    def check_stop(self, sub: Subroutine | None = None) -> None:
        if (sub or self.current()).stopping.is_set():
            raise MissionStopped

    def stop_all(self) -> None:
        self._stopping.set()
        with self._lock:
            alive = list(self._alive)
        for sub in alive:
            sub.stop()

    def _on_failure(self, failure: MissionFailure) -> None:
        sub = getattr(self._local, "sub", None)
        self.fail(failure.cause, failure.detail, mission_line(sys._getframe(1)), sub)

    def fail(self, cause: str, detail: str, line: int | None, sub: Subroutine | None) -> None:
        """Report the mission's failure (the first one only) and stop every subroutine."""
        with self._lock:
            first, self._failed = not self._failed, True
        if first:
            self._flush_trace()
            name = sub.name if sub is not None else "main"
            self.send({"t": "fail", "cause": cause, "detail": detail, "line": line, "sub": name})
        self.stop_all()

    # -- subroutines ---------------------------------------------------------------------------
    def start(self, fn: Callable[[], Any], name: str | None = None) -> Handle:
        """Start ``fn`` as a subroutine (``name`` from the function when not given)."""
        if not callable(fn):
            raise TypeError(f"run() takes functions (e.g. lambda: patrol(d)), not {type(fn).__name__}")
        label = name or f"{getattr(fn, '__name__', 'subroutine').strip('<>')}-{next(self._names)}"
        sub = Subroutine(label)
        with self._lock:
            if len(self._alive) >= self._max_subroutines:
                refused = True
            else:
                refused = False
                self._alive.add(sub)
        if refused:
            raise SubroutineLimit(
                f"run() would start more than {self._max_subroutines} subroutines running at once"
            )
        if self._stopping.is_set():
            sub.stop()
        threading.Thread(target=self._body, args=(sub, fn), name=label, daemon=True).start()
        return Handle(sub)

    def _body(self, sub: Subroutine, fn: Callable[[], Any]) -> None:
        self._local.sub = sub
        try:
            sub.result = fn()
        except MissionStopped:
            pass
        except MissionFailure as exc:
            sub.error = exc  # reported by the hook when it was raised
        except RecursionError as exc:
            self._fail_from(
                sub, exc, "recursion_limit", f"recursion deeper than {sys.getrecursionlimit()} calls"
            )
        except MemoryError as exc:
            self._fail_from(
                sub, exc, "memory_limit", f"the mission ran out of its {self._memory_mb} MiB of memory"
            )
        except BaseException as exc:  # the mission's own bug: whatever it raised fails the mission
            self._fail_from(sub, exc, "script", f"{type(exc).__name__}: {exc}")
        finally:
            sub.done.set()
            with self._lock:
                self._alive.discard(sub)
                last = not self._alive
            if last:  # every subroutine ended: the mission's success unless it failed first
                self._flush_trace()
                self.send({"t": "done"})

    def _fail_from(self, sub: Subroutine, exc: BaseException, cause: str, detail: str) -> None:
        sub.error = exc
        self.fail(cause, detail, traceback_line(exc.__traceback__) or sub.line, sub)

    def wait_for(self, handle: Handle) -> None:
        sub = self.current()
        while not handle._sub.done.wait(POLL_S):
            self.check_stop(sub)
        self.check_stop(sub)

    def sleep(self, seconds: float) -> None:
        sub = self.current()
        if sub.stopping.wait(seconds):
            raise MissionStopped

    def block_until(self, ready: Callable[[], bool], cond: threading.Condition) -> None:
        """Wait on ``cond`` (held by the caller) until ``ready()``, stoppable."""
        sub = self.current()
        while not ready():
            self.check_stop(sub)
            cond.wait(POLL_S)

    # -- trace and log -------------------------------------------------------------------------
    def trace_hook(self) -> Callable[[int], None]:
        """The ``_trace_`` hook run before every statement: a stop point and a trace step. A
        closure over locals: it runs millions of times in a busy mission."""
        local, offer = self._local, self._trace.offer

        def trace(line: int) -> None:
            sub = local.sub
            if sub.stopped:
                raise MissionStopped
            if line != sub.line:
                sub.line = line
                offer((time.time_ns() // 1_000_000, line, sub.name))

        return trace

    def trace_loop(self) -> None:
        while True:
            time.sleep(TRACE_FLUSH_S)
            steps = self._trace.take()
            if steps:
                self.send({"t": "trace", "steps": steps, "coalesced": self._trace.coalesced})

    def _flush_trace(self) -> None:
        steps = self._trace.flush()
        if steps:
            self.send({"t": "trace", "steps": steps, "coalesced": self._trace.coalesced})

    def log(self, text: str) -> None:
        sub = self.current()
        size = len(text.encode("utf-8", "replace"))
        with self._lock:
            over = size > self._log_left
            if not over:
                self._log_left -= size
        if over:
            raise LogLimit(
                f"a log line of {size} bytes would take the mission's log over {self._log_max} bytes"
            )
        self.send({"t": "log", "text": text, "sub": sub.name, "at": now_ms()})
