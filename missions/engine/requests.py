"""The supervisor's answers to the sandbox's requests, and its checks of everything the sandbox says.

The sandbox is assumed compromised: each message is checked for shape before anything acts on it,
and one that does not fit the protocol ends the mission with ``security``. Requests that wait on the
fleet (commands, telemetry, assignment …) each run on a thread of their own, so the mission's
subroutines wait in parallel; a request the sandbox cancels is told to the executor, which stops the
drone's command.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from missions.engine.api import Cause
from missions.engine.assignment import Requirement
from missions.engine.errors import MissionAbort
from missions.engine.executor import Stopped, Ticket
from missions.engine.session import Session, now_ms
from missions.sandbox import protocol
from missions.sandbox.throttle import TraceThrottle

log = logging.getLogger("missions.engine")

#: Causes the sandbox may report itself (the others come from the supervisor's own knowledge).
CHILD_CAUSES = frozenset(
    {
        Cause.SCRIPT, Cause.CMD_PARSE, Cause.SECURITY, Cause.RECURSION_LIMIT, Cause.MEMORY_LIMIT,
        Cause.SUBROUTINE_LIMIT, Cause.LOG_LIMIT, Cause.SENSOR, Cause.REVOKED, Cause.CMD_EXEC,
        Cause.REQUIREMENTS, Cause.IRREPLACEABLE, Cause.PLUGIN_ERROR, Cause.PLUGIN_PARAM,
        Cause.PLUGIN_MISSING, Cause.PLUGIN_DISABLED, Cause.TIMEOUT, Cause.UNEXPECTED,
    }
)  # fmt: skip
#: Requests answered on the reading thread: quick reads of Redis.
INLINE_OPS = frozenset({"drone"})
MAX_NAME = 128
MAX_REQUIREMENTS = 64
#: A timestamp from the sandbox further than this from the supervisor's clock is replaced by it.
MAX_SKEW_MS = 60_000


class Violation(Exception):
    """A message from the sandbox that does not fit the protocol."""


def _text(value: Any, what: str, limit: int = MAX_NAME) -> str:
    if not isinstance(value, str) or len(value) > limit:
        raise Violation(f"{what} is not text of at most {limit} characters")
    return value


def _line(value: Any) -> int | None:
    if value is None or (type(value) is int and 0 < value < 10_000_000):
        return value
    raise Violation(f"line {str(value)[:40]!r} is not a line number")


def _at(value: Any) -> int:
    now = now_ms()
    return value if type(value) is int and abs(value - now) <= MAX_SKEW_MS else now


class RequestHandler:
    def __init__(self, session: Session, send: Any, max_in_flight: int):
        self._session = session
        self._send = send
        self._max_in_flight = max_in_flight
        self._lock = threading.Lock()
        self._tickets: dict[int, Ticket] = {}
        #: Request ids only increase (the sandbox numbers them as it writes them).
        self._last_id = 0
        limits = session.spec.limits
        self._log_left = limits.max_log_bytes
        # The sandbox already keeps to the rate; headroom for its batching.
        self._trace = TraceThrottle(limits.trace_rate * 1.5)
        self.ready = threading.Event()
        self.done = threading.Event()
        self.trace_coalesced = 0
        self.trace_dropped = 0

    def handle(self, message: dict[str, Any]) -> None:
        """One message from the sandbox; raises :class:`Violation` for one that breaks the rules."""
        kind = message["t"]
        if kind == "call":
            self._call(message)
        elif kind == "cancel":
            with self._lock:
                ticket = self._tickets.get(message.get("id"))  # type: ignore[arg-type]
            if ticket is not None:
                self._session.executor.cancel(ticket)
        elif kind == "log":
            self._log(message)
        elif kind == "trace":
            self._steps(message)
        elif kind == "fail":
            self._fail(message)
        elif kind == "done":
            self.done.set()
            self._session.conclude(Cause.SUCCESS, None, None)
        elif kind == "ready":
            self.ready.set()

    def cancel_all(self) -> None:
        with self._lock:
            tickets = list(self._tickets.values())
        for ticket in tickets:
            self._session.executor.cancel(ticket)

    # -- requests ------------------------------------------------------------------------------
    def _call(self, message: dict[str, Any]) -> None:
        call_id, op, args = message.get("id"), message.get("op"), message.get("args")
        if type(call_id) is not int or call_id <= self._last_id:
            raise Violation(f"request id {str(call_id)[:40]!r} is not a new number (above {self._last_id})")
        if op not in protocol.OPS or not isinstance(args, dict) or not set(args) <= protocol.OPS[op]:
            raise Violation(
                f"request {str(op)[:40]!r} with arguments {str(args)[:200]} is not one of the protocol"
            )
        line = _line(message.get("line"))
        _text(message.get("sub"), "the subroutine's name")
        ticket = Ticket()
        with self._lock:
            if len(self._tickets) >= self._max_in_flight:
                raise Violation(f"more than {self._max_in_flight} requests at once")
            self._last_id = call_id
            self._tickets[call_id] = ticket
        if op in INLINE_OPS:
            self._serve(call_id, op, args, line, ticket)
        else:
            threading.Thread(
                target=self._serve,
                args=(call_id, op, args, line, ticket),
                name=f"request-{op}-{call_id}",
                daemon=True,
            ).start()

    def _serve(self, call_id: int, op: str, args: dict[str, Any], line: int | None, ticket: Ticket) -> None:
        reply: dict[str, Any] | None
        try:
            reply = {"t": "reply", "id": call_id, "ok": True, "value": self._dispatch(op, args, ticket)}
        except Stopped:
            reply = None
        except MissionAbort as exc:
            self._session.conclude(exc.cause, exc.detail, line)
            reply = {"t": "reply", "id": call_id, "ok": False, "cause": str(exc.cause), "detail": exc.detail}
        except Violation as exc:
            self._session.conclude(Cause.SECURITY, f"the sandbox broke the protocol: {exc}", line)
            reply = None
        except Exception as exc:  # an engine bug: the mission ends, the worker goes on
            log.exception("mission %s: request %s failed", self._session.spec.mission_id, op)
            self._session.conclude(
                Cause.UNEXPECTED, f"engine error in {op}: {type(exc).__name__}: {exc}", line
            )
            reply = {"t": "reply", "id": call_id, "ok": False, "cause": "unexpected", "detail": str(exc)}
        finally:
            with self._lock:
                self._tickets.pop(call_id, None)
        if reply is not None and not ticket.cancelled.is_set():
            self._send(reply)

    def _dispatch(self, op: str, args: dict[str, Any], ticket: Ticket) -> Any:
        session = self._session
        if op == "drone":
            return session.snapshot(args.get("handle"))  # type: ignore[arg-type]
        if op == "command":
            return session.command(args.get("handle"), args.get("body"), args.get("until"), ticket)  # type: ignore[arg-type]
        if op == "telemetry":
            return session.next_telemetry(args.get("handle"), ticket)  # type: ignore[arg-type]
        if op == "assign":
            raw = args.get("requirements")
            if not isinstance(raw, list) or not 0 < len(raw) <= MAX_REQUIREMENTS:
                raise Violation("assign needs a list of 1 to 64 requirements")
            slots = session.assign([Requirement.parse(r) for r in raw])
            return [{"handle": s.handle, "id": s.drone_id} for s in slots]
        if op == "revoke":
            return session.revoke(args.get("handle"))  # type: ignore[arg-type]
        if op == "replace":
            return {"id": session.replace(args.get("handle"), ticket)}  # type: ignore[arg-type]
        if op == "enable":
            params = args.get("params")
            if not isinstance(params, dict) or len(params) > MAX_REQUIREMENTS:
                raise Violation("enable needs an object of parameters")
            return session.plugins.enable(_text(args.get("name"), "the plugin's name"), params)
        return session.plugins.disable(_text(args.get("name"), "the plugin's name"))

    # -- notifications -------------------------------------------------------------------------
    def _log(self, message: dict[str, Any]) -> None:
        text = _text(message.get("text"), "a log line", protocol.MAX_CHILD_FRAME)
        sub = _text(message.get("sub"), "the subroutine's name")
        size = len(text.encode("utf-8", "replace"))
        with self._lock:
            over = size > self._log_left
            self._log_left -= 0 if over else size
        if over:
            limit = self._session.spec.limits.max_log_bytes
            self._session.conclude(Cause.LOG_LIMIT, f"the mission's log went over {limit} bytes", None)
            return
        self._session.recorder.log(text, at_ms=_at(message.get("at")), subroutine=sub)

    def _steps(self, message: dict[str, Any]) -> None:
        steps = message.get("steps")
        if not isinstance(steps, list):
            raise Violation("trace steps are not a list")
        coalesced = message.get("coalesced", 0)
        if type(coalesced) is int:
            self.trace_coalesced = coalesced
        for step in steps:
            if not isinstance(step, list) or len(step) != 3:
                raise Violation("a trace step is not [at, line, subroutine]")
            line = _line(step[1])
            self._trace.offer((_at(step[0]), line or 0, _text(step[2], "the subroutine's name")))
        self.flush_trace(force=False)

    def flush_trace(self, force: bool) -> None:
        before = self._trace.coalesced
        steps = self._trace.flush() if force else self._trace.take()
        self.trace_dropped += self._trace.coalesced - before
        spec = self._session.spec
        for at_ms, line, sub in steps:
            self._session.recorder.trace(at_ms=at_ms, line=line, subroutine=sub, block_id=spec.block_id(line))

    def _fail(self, message: dict[str, Any]) -> None:
        try:
            cause = Cause(str(message.get("cause")))
        except ValueError:
            raise Violation(f"unknown cause {str(message.get('cause'))[:40]!r}") from None
        if cause not in CHILD_CAUSES:
            raise Violation(f"the sandbox may not end a mission with cause {cause}")
        detail = _text(message.get("detail"), "a failure's detail", 16 * 1024)
        self._session.conclude(cause, detail, _line(message.get("line")))
