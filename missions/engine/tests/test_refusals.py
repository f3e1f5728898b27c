"""The supervisor trusts nothing the sandbox says: forged or malformed messages end the mission
with ``security`` and reach no drone (the supervisor's side, fed the messages a sandbox that
escaped its code could send)."""

from __future__ import annotations

import io
from typing import Any

import pytest

from fleet.client import FleetClient
from missions.engine.api import Cause
from missions.engine.requests import RequestHandler, Violation
from missions.engine.session import SafeRecorder, Session
from missions.engine.tests.support import MemoryRecorder, mission_spec, wait_for
from missions.sandbox import protocol
from plugins.registry import PluginRegistry


@pytest.fixture
def handler(bare_fleet: FleetClient) -> tuple[RequestHandler, Session, list[dict[str, Any]]]:
    session = Session(mission_spec("pass"), bare_fleet, SafeRecorder(MemoryRecorder()), PluginRegistry())
    replies: list[dict[str, Any]] = []
    return RequestHandler(session, replies.append, max_in_flight=4), session, replies


def call(op: str, args: dict[str, Any], call_id: int = 1) -> dict[str, Any]:
    return {"t": "call", "id": call_id, "op": op, "args": args, "sub": "main", "line": 3}


def test_a_command_for_a_drone_never_held_is_refused(handler: Any) -> None:
    requests, session, replies = handler
    requests.handle(call("command", {"handle": 99, "body": {"mode": "action", "cmd": "arm"}, "until": "end"}))
    verdict = wait_for(lambda: session.verdict, "the verdict")
    assert (verdict.cause, verdict.line) == (Cause.SECURITY, 3)
    assert "never held (99)" in (verdict.detail or "")
    assert replies[0]["ok"] is False


def test_a_drone_named_by_id_instead_of_handle_is_refused(handler: Any) -> None:
    requests, session, _ = handler
    requests.handle(call("drone", {"handle": "drone01"}))
    assert session.verdict is not None and session.verdict.cause is Cause.SECURITY


@pytest.mark.parametrize(
    "message",
    [
        call("shell", {}),
        call("drone", {"handle": 1, "droneId": "drone01"}),
        {"t": "call", "id": "1", "op": "drone", "args": {"handle": 1}, "sub": "main", "line": 1},
        {"t": "call", "id": 2, "op": "drone", "args": {"handle": 1}, "sub": "x" * 500, "line": 1},
        {"t": "fail", "cause": "success", "detail": "all good", "line": 1},
        {"t": "fail", "cause": "launch", "detail": "", "line": 1},
        {"t": "log", "text": 42, "sub": "main", "at": 0},
        {"t": "trace", "steps": [[0, "one", "main"]]},
    ],
)
def test_a_message_outside_the_protocol_is_a_violation(handler: Any, message: dict[str, Any]) -> None:
    requests, _, _ = handler
    with pytest.raises(Violation):
        requests.handle(message)


def test_a_request_id_used_twice_or_going_back_is_a_violation(handler: Any) -> None:
    requests, _, _ = handler
    requests.handle(call("disable", {"name": "x"}, call_id=7))
    with pytest.raises(Violation, match="not a new number"):
        requests.handle(call("disable", {"name": "x"}, call_id=7))
    with pytest.raises(Violation, match=r"not a new number \(above 7\)"):
        requests.handle(call("disable", {"name": "x"}, call_id=3))


def test_more_requests_at_once_than_subroutines_is_a_violation(handler: Any) -> None:
    requests, _, _ = handler
    session = requests._session
    session.pause.set(True)  # commands wait while paused: they pile up
    body = {"mode": "action", "cmd": "arm"}
    slot = session.holdings.add("drone01", "any")
    for i in range(4):
        requests.handle(call("command", {"handle": slot.handle, "body": body, "until": "end"}, call_id=i + 1))
    with pytest.raises(Violation, match="more than 4 requests at once"):
        requests.handle(call("command", {"handle": slot.handle, "body": body, "until": "end"}, call_id=9))
    session.conclude(Cause.USER, None, None)


def test_the_sandbox_may_not_declare_its_own_success(handler: Any) -> None:
    requests, _, _ = handler
    with pytest.raises(Violation, match="may not end a mission with cause success"):
        requests.handle({"t": "fail", "cause": "success", "detail": "", "line": None})


def test_an_oversized_or_malformed_frame_is_a_protocol_violation() -> None:
    big = io.BytesIO((protocol.MAX_CHILD_FRAME + 1).to_bytes(4, "big") + b"x")
    with pytest.raises(protocol.ProtocolViolation, match="exceeds"):
        protocol.read_frame(big, protocol.MAX_CHILD_FRAME, protocol.CHILD_MESSAGES)
    junk = io.BytesIO((5).to_bytes(4, "big") + b"nope!")
    with pytest.raises(protocol.ProtocolViolation, match="not JSON"):
        protocol.read_frame(junk, protocol.MAX_CHILD_FRAME, protocol.CHILD_MESSAGES)
    wrong = io.BytesIO(protocol.encode({"t": "init", "source": ""}))
    with pytest.raises(protocol.ProtocolViolation, match="unexpected message"):
        protocol.read_frame(wrong, protocol.MAX_CHILD_FRAME, protocol.CHILD_MESSAGES)
    cut = io.BytesIO(protocol.encode({"t": "done"})[:-2])
    with pytest.raises(protocol.ProtocolViolation, match="closed in the middle"):
        protocol.read_frame(cut, protocol.MAX_CHILD_FRAME, protocol.CHILD_MESSAGES)


def test_after_the_verdict_a_late_request_starts_nothing(bare_fleet: FleetClient) -> None:
    from plugins.registry import PluginSpec

    started: list[str] = []

    class Plugin:
        def __init__(self, params: Any):
            started.append("built")

        def start(self, ctx: Any) -> None: ...

        def on_telemetry(self, ctx: Any, drone_id: str) -> None: ...

        def stop(self, ctx: Any) -> None: ...

    recorder = MemoryRecorder()
    registry = PluginRegistry([PluginSpec("late", "1.0", Plugin)])
    session = Session(mission_spec("pass"), bare_fleet, SafeRecorder(recorder), registry)
    replies: list[dict[str, Any]] = []
    requests = RequestHandler(session, replies.append, max_in_flight=4)
    slot = session.holdings.add("drone01", "any")
    session.conclude(Cause.USER, None, None)
    requests.handle(call("enable", {"name": "late", "params": {}}, call_id=1))
    requests.handle(call("replace", {"handle": slot.handle}, call_id=2))
    wait_for(lambda: not requests._tickets, "both requests handled")
    assert (started, recorder.plugin_updates, replies) == ([], [], [])
    assert session.holdings.resolve(slot.handle) == "drone01"
