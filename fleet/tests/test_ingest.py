"""The ingest thread's order of work, with its real collaborators (their threads not started, so
what it hands them stays queued and countable)."""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping
from typing import Any

from rclpy.serialization import serialize_message
from std_msgs.msg import String

from agent.protocol import codec
from agent.protocol.signing import body_of
from fleet.bridge.auth import BridgeAuth
from fleet.bridge.counters import Counters
from fleet.bridge.db_writer import DbWriter
from fleet.bridge.hooks import HookRunner
from fleet.bridge.ingest import Ingest
from fleet.bridge.redis_writer import RedisWriter
from fleet.domain.events import Event
from fleet.domain.settings import FleetSettings
from fleet.domain.updater import StatusUpdater
from fleet.tests import messages
from tests.support.keys import drone_signer, run_keystore


def _ingest(counters: Counters, publish_command: Any = lambda payload: None, **options: Any) -> Ingest:
    """An ingest thread (not started) whose drone ``d1`` is known and ready, with real writers
    that are never started: what it hands them stays queued."""
    updater = StatusUpdater(FleetSettings())
    updater.apply_telemetry(messages.telemetry("d1"))
    redis_writer = RedisWriter(client=None, counters=counters)  # type: ignore[arg-type]  # never started
    auth = BridgeAuth(run_keystore(), window_ms=30_000)
    return Ingest(
        updater, redis_writer, DbWriter(counters), HookRunner(lambda event: None), counters,
        auth=auth, publish_command=publish_command, **options,
    )  # fmt: skip


def _payload(message: dict[str, Any], kind: str = "telemetry") -> bytes:
    """``message`` as the bridge's raw subscription hands it over: a serialized ``String``, signed
    by its drone."""
    sealed = drone_signer(message["droneId"]).seal(kind, json.dumps(message))
    return serialize_message(String(data=sealed))


def test_a_command_is_sent_before_a_backlog_of_telemetry_is_worked_off() -> None:
    counters = Counters()
    telemetry_handled_at_send: list[int] = []
    sent = threading.Event()

    def publish_command(payload: str) -> None:
        telemetry_handled_at_send.append(counters.totals().get("received.telemetry", 0) - ingest.backlog())
        assert json.loads(body_of(payload))["cmd"] == "arm"
        sent.set()

    ingest = _ingest(counters, publish_command)  # d1 known and ready before the backlog
    backlog = 2000
    for _ in range(backlog):
        ingest.submit_message("telemetry", _payload(messages.telemetry("d1")))
    message = {"mode": "action", "cmd": "arm", "droneId": "d1", "timestamp": codec.now_ms(), "cmdId": "c1"}
    ingest.submit_command({"message": message, "source": {"kind": "user", "name": "op"}})
    ingest.start()
    try:
        assert sent.wait(10), "the command was never published"
    finally:
        ingest.stop()
    assert telemetry_handled_at_send[0] <= 1, telemetry_handled_at_send  # not after the 2,000
    assert counters.totals().get("sent.command") == 1
    assert counters.totals().get("received.telemetry") == backlog


def test_a_status_is_handled_before_a_backlog_of_telemetry_is_worked_off() -> None:
    counters = Counters()
    ingest = _ingest(counters)
    telemetry_handled_at_status: list[int] = []
    apply_status = ingest.updater.apply_status

    def spy(msg: Mapping[str, Any]) -> list[Event]:
        telemetry_handled_at_status.append(counters.totals()["received.telemetry"] - ingest.backlog())
        return apply_status(msg)

    ingest.updater.apply_status = spy  # type: ignore[method-assign]
    backlog = 2000
    for _ in range(backlog):
        ingest.submit_message("telemetry", _payload(messages.telemetry("d1")))
    status = messages.status("d1", command="arm", cmdId="c1", state="success")
    ingest.submit_message("status", _payload(status, "status"))
    ingest.start()
    ingest.stop()
    assert len(telemetry_handled_at_status) == 1, "the status was handled once"
    assert telemetry_handled_at_status[0] <= 1, telemetry_handled_at_status  # not after the 2,000
    assert counters.totals().get("received.telemetry") == backlog


def test_past_the_backlog_limit_messages_are_dropped_and_counted_statuses_included() -> None:
    counters = Counters()
    ingest = _ingest(counters, max_backlog=10)
    telemetry = _payload(messages.telemetry("d1"))
    status = _payload(messages.status("d1", cmdId="c1", state="success"), "status")
    for _ in range(8):
        ingest.submit_message("telemetry", telemetry)
    for _ in range(4):
        ingest.submit_message("status", status)
    ingest.submit_message("telemetry", telemetry)
    totals = counters.totals()
    assert totals["dropped.status.backlog"] == 2
    assert totals["dropped.telemetry.backlog"] == 1
    assert ingest.backlog() == 10


def test_past_the_limit_the_oldest_waited_command_is_forgotten_and_counted(monkeypatch) -> None:
    monkeypatch.setattr("fleet.bridge.ingest.MAX_WAITED", 2)
    counters = Counters()
    published: list[str] = []
    ingest = _ingest(counters, published.append)
    for index in range(3):
        message = {
            "mode": "action",
            "cmd": "arm",
            "droneId": "d1",
            "timestamp": codec.now_ms(),
            "cmdId": f"c{index}",
        }
        ingest.submit_command({"message": message, "source": {"kind": "user", "name": "op"}, "reply": True})
    ingest.start()
    ingest.stop()
    assert len(published) == 3  # every command is still sent
    assert counters.totals().get("dropped.command.wait_forgotten") == 1


def test_telemetry_that_waited_too_long_in_the_queue_is_dropped_unread_and_counted() -> None:
    """A bridge behind its input sheds telemetry older than the limit before checking its
    signature, so that what it does handle stays recent (and a fresh sample still goes through)."""
    counters = Counters()
    ingest = _ingest(counters, telemetry_max_wait_ms=1000)
    now_ms = codec.now_ms()
    ingest._handle(("telemetry", _payload(messages.telemetry("d1")), now_ms - 5000))
    assert counters.totals().get("dropped.telemetry.late") == 1
    assert ingest._redis.backlog() == 0, "nothing of the late sample was written"
    ingest._handle(("telemetry", _payload(messages.telemetry("d1")), codec.now_ms()))
    assert counters.totals().get("dropped.telemetry.late") == 1
    assert ingest._redis.backlog() > 0, "the fresh sample was written"
