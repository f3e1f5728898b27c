"""The ingest thread's order of work, with its real collaborators (their threads not started, so
what it hands them stays queued and countable)."""

from __future__ import annotations

import json
import threading

from rclpy.serialization import serialize_message
from std_msgs.msg import String

from agent.protocol import codec
from fleet.bridge.counters import Counters
from fleet.bridge.db_writer import DbWriter
from fleet.bridge.hooks import HookRunner
from fleet.bridge.ingest import Ingest
from fleet.bridge.redis_writer import RedisWriter
from fleet.domain.settings import FleetSettings
from fleet.domain.updater import StatusUpdater
from fleet.tests import messages


def test_a_command_is_sent_before_a_backlog_of_telemetry_is_worked_off() -> None:
    updater = StatusUpdater(FleetSettings())
    updater.apply_telemetry(messages.telemetry("d1"))  # known and ready before the backlog
    counters = Counters()
    redis_writer = RedisWriter(client=None, counters=counters)  # type: ignore[arg-type]  # never started
    telemetry_handled_at_send: list[int] = []
    sent = threading.Event()

    def publish_command(payload: str) -> None:
        telemetry_handled_at_send.append(counters.totals().get("received.telemetry", 0) - ingest.backlog())
        assert json.loads(payload)["cmd"] == "arm"
        sent.set()

    ingest = Ingest(
        updater,
        redis_writer,
        DbWriter(counters),
        HookRunner(lambda event: None),
        counters,
        publish_command=publish_command,
    )
    backlog = 2000
    for _ in range(backlog):
        ingest.submit_message(
            "telemetry", serialize_message(String(data=json.dumps(messages.telemetry("d1"))))
        )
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


def test_past_the_limit_the_oldest_waited_command_is_forgotten_and_counted(monkeypatch) -> None:
    monkeypatch.setattr("fleet.bridge.ingest.MAX_WAITED", 2)
    updater = StatusUpdater(FleetSettings())
    updater.apply_telemetry(messages.telemetry("d1"))
    counters = Counters()
    redis_writer = RedisWriter(client=None, counters=counters)  # type: ignore[arg-type]  # never started
    published: list[str] = []
    ingest = Ingest(
        updater, redis_writer, DbWriter(counters), HookRunner(lambda event: None), counters,
        publish_command=published.append,
    )  # fmt: skip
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
