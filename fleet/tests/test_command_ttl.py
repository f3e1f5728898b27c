"""Commands are not replayed late: a command queued while the bridge was down (killed with -9,
its alive key still there for a few seconds) and found by the next bridge past its time to live
is dropped, counted, logged in the audit trail and failed to its waiter with ``expired``."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import redis

from fleet.client import FleetClient
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.tests import messages
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, DroneNode, wait_for, wait_record, wait_rows

TTL_MS = 1000
OPERATOR = CommandSource(SourceKind.TOKEN, "operator")
ARM = {"mode": "action", "cmd": "arm"}


def test_a_command_queued_while_the_bridge_was_down_expires_instead_of_being_replayed(
    bridge_redis_url: str, bridge_db: Path, topics: dict[str, str], rdb: redis.Redis
) -> None:
    env = {**BRIDGE_ENV, "FLEETDECK_DRONE_TIMEOUT_MS": "60000", "FLEETDECK_COMMAND_TTL_MS": str(TTL_MS)}
    database_url = f"sqlite:///{bridge_db}"
    client = FleetClient(bridge_redis_url, settings=FleetSettings(drone_timeout_ms=60_000))
    node = DroneNode(topics)
    first = BridgeProcess(bridge_redis_url, database_url, topics, **env)
    second = None
    try:
        node.wait_matched()
        node.publish("telem", messages.telemetry("late01"))
        wait_record(rdb, "late01", lambda r: r["state"] == "ready", "ready")
        first.proc.kill()
        first.proc.wait(10)

        answer: dict[str, Any] = {}

        def wait_for_land() -> None:
            body = {"mode": "action", "cmd": "land", "cmdId": "land-1"}
            answer["result"] = client.send_and_wait("late01", body, OPERATOR, until="end", timeout_s=60)

        waiter = threading.Thread(target=wait_for_land, daemon=True)
        waiter.start()
        queued_ms = int(time.time() * 1000)
        # Past the time to live (and the ground's clock tolerance) before any bridge can take it.
        wait_for(lambda: time.time() * 1000 - queued_ms > TTL_MS + 600, 10, "the command to age")
        second = BridgeProcess(bridge_redis_url, database_url, topics, **env)
        waiter.join(60)
        _, status = answer["result"]
        assert status is not None, "the waiter heard nothing"
        assert (status["state"], status["reason"], status["terminal"]) == ("failure", "expired", True)
        assert "time to live" in status["detail"]
        assert node.commands_for("late01") == []  # never published
        counted = wait_for(lambda: client.counters().get("dropped.command.expired"), 10, "the drop counted")
        assert counted == 1
        [(text,)] = wait_rows(
            bridge_db,
            "SELECT text FROM fleet_eventlog WHERE drone_id = ? AND level = 'WARN' AND text LIKE 'Not sent%'",
            "late01",
            count=1,
        )
        assert text.startswith("Not sent land (by token operator): expired, the command was")
        assert "dropped command message (expired)" in second.output()

        # A command sent now is published as usual (sent again every few seconds: DDS drops what
        # the new bridge publishes before it has matched this node's subscription).
        sent: list[tuple[str, float]] = []

        def published() -> bool:
            if not sent or time.monotonic() - sent[-1][1] > 3:
                sent.append((client.send_command("late01", ARM, OPERATOR), time.monotonic()))
            arrived = {c["cmdId"] for c in node.commands_for("late01")}
            return any(cmd_id in arrived for cmd_id, _ in sent)

        wait_for(published, 60, "a fresh command published")
        assert [c["cmd"] for c in node.commands_for("late01")] == ["arm"] * len(node.commands_for("late01"))
    finally:
        if second is not None:
            second.stop()
        first.stop()
        node.close()
