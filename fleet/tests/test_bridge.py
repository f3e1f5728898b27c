"""The bridge as a real ``manage.py fleet_bridge`` process, fed by a real ROS 2 node that talks
like a drone, observed through real Redis and its SQLite file."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import redis

from agent.protocol import validate
from agent.protocol.schemas import MAX_MESSAGE_BYTES
from fleet.bridge import keys
from fleet.client import FleetClient
from fleet.domain.errors import DroneNotAssignable, DroneNotForgettable, DroneNotFound
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.redis_values import text
from fleet.tests import hooks, messages
from fleet.tests.support import (
    BridgeProcess,
    DroneNode,
    Subscriber,
    db_rows,
    record,
    wait_for,
    wait_record,
    wait_rows,
)
from tests.support.keys import drone_signer
from tests.support.present import present, stored_json

ALICE = CommandSource(SourceKind.USER, "alice")


@pytest.fixture
def client(bridge_redis_url: str, bridge: BridgeProcess) -> FleetClient:
    return FleetClient(bridge_redis_url, settings=FleetSettings(drone_timeout_ms=1500))


def test_it_registers_a_drone_from_its_first_telemetry(drone_node: DroneNode, rdb: redis.Redis) -> None:
    drone_node.publish("telem", messages.telemetry("reg01"))
    rec = wait_record(rdb, "reg01", lambda r: r["state"] == "ready", "state ready")
    assert "reg01" in rdb.smembers(keys.DRONES)
    assert "telem" not in rec  # the telemetry has a key of its own, written on every message
    telem = stored_json(rdb.get(keys.telem("reg01")))
    assert telem["droneId"] == "reg01"
    assert telem["receivedMs"] >= telem["timestamp"] - 1000
    assert telem["battery"] == {"remaining_percent": 0.98, "voltage": 12.15}


def test_it_publishes_every_telemetry_message_on_the_drone_channel(
    drone_node: DroneNode, rdb: redis.Redis
) -> None:
    sub = Subscriber(rdb, keys.telem_channel("chan01"))
    try:
        time.sleep(0.2)
        for i in range(50):
            drone_node.publish("telem", messages.telemetry("chan01", heading=float(i)))
        wait_for(lambda: len(sub.snapshot()) >= 50, 15, "50 telemetry messages on the channel")
        assert [m["heading"] for m in sub.snapshot()] == [float(i) for i in range(50)]
        latest = stored_json(rdb.get(keys.telem("chan01")))
        assert latest["heading"] == 49.0
    finally:
        sub.close()


def test_it_publishes_state_changes_on_the_events_channel(drone_node: DroneNode, rdb: redis.Redis) -> None:
    events = Subscriber(rdb, keys.EVENTS)
    try:
        time.sleep(0.2)
        drone_node.publish("telem", messages.telemetry("state01"))
        wait_record(rdb, "state01", lambda r: r["state"] == "ready", "ready")
        drone_node.publish("telem", messages.telemetry("state01", armed=True, landed_state="in_air"))
        changed = events.wait(
            lambda e: e["event"] == "StateChanged" and e["drone_id"] == "state01" and e["new"] == "hold",
            "StateChanged to hold",
        )
        assert changed["old"] == "ready"
        assert wait_record(rdb, "state01", lambda r: r["state"] == "hold", "hold")["revision"] > 1
    finally:
        events.close()


def test_it_keeps_telemetry_history_and_event_log_rows(drone_node: DroneNode, bridge_db: Path) -> None:
    for i in range(10):
        drone_node.publish("telem", messages.telemetry("hist01", heading=float(i)))
    rows = wait_rows(
        bridge_db, "SELECT data, mission_id FROM fleet_telemetrysample WHERE drone_id = ?", "hist01", count=10
    )
    assert sorted(json.loads(data)["heading"] for data, _ in rows) == [float(i) for i in range(10)]
    assert {mission for _, mission in rows} == {None}
    logs = wait_rows(
        bridge_db,
        "SELECT level, text, source_kind, source_name FROM fleet_eventlog WHERE drone_id = ?",
        "hist01",
        count=1,
    )
    assert ("INFO", "Registered", "drone", "hist01") in logs


def bad_messages() -> dict[str, str]:
    """One payload per drop reason (built when used: the skew check needs fresh timestamps)."""
    return {
        "invalid_json": "{not json",
        "not_object": "[1, 2, 3]",
        "no_drone_id": json.dumps({k: v for k, v in messages.telemetry("x").items() if k != "droneId"}),
        "schema": json.dumps(messages.telemetry("bad01", armed="yes")),
        "oversized": json.dumps(messages.telemetry("bad01", junk="x" * (MAX_MESSAGE_BYTES + 1))),
        "non_finite": json.dumps(messages.telemetry("bad01")).replace('"heading": -0.29', '"heading": NaN'),
        "timestamp_skew": json.dumps(messages.telemetry("bad01", timestamp=1_000)),
    }


def test_it_drops_malformed_messages_counts_them_and_stays_alive(
    drone_node: DroneNode, rdb: redis.Redis, bridge: BridgeProcess
) -> None:
    before = {k: int(v) for k, v in rdb.hgetall(keys.COUNTERS).items()}
    bad = bad_messages()
    for _ in range(3):
        for raw in bad.values():
            drone_node.publish("telem", raw)
    sealed = drone_signer("bad01").seal_bytes("telemetry", b'{"\xff"}')  # signed, but not UTF-8
    not_utf8 = b"\x00\x01\x00\x00" + (len(sealed) + 1).to_bytes(4, "little") + sealed + b"\x00"
    drone_node.publish("telem", not_utf8)  # as a foreign publisher could: the bytes as they are
    drone_node.publish("status", '{"droneId": "bad01", "timestamp": 1}')  # neither command nor component
    drone_node.publish("sensors", "null")
    drone_node.publish("telem", messages.telemetry("good01"))
    wait_record(rdb, "good01", lambda r: r["state"] == "ready", "the valid message after the garbage")

    def counted() -> dict[str, int] | None:
        now = {text(k): int(v) for k, v in rdb.hgetall(keys.COUNTERS).items()}
        delta = {k: now.get(k, 0) - before.get(k, 0) for k in now}
        wanted = [f"dropped.telemetry.{reason}" for reason in bad]
        return delta if all(delta.get(k, 0) >= 3 for k in wanted) else None

    delta = wait_for(counted, 10, "every drop counted in fd:bridge:counters")
    assert delta["dropped.telemetry.encoding"] == 1
    assert delta["dropped.status.schema"] == 1
    assert delta["dropped.sensor.not_object"] == 1
    assert record(rdb, "bad01") is None, "a dropped message must not register its drone"
    assert bridge.proc.poll() is None
    # A flood of garbage logs a line per reason every few seconds, not one per message.
    assert bridge.output().count("dropped telemetry message (invalid_json)") == 1


def test_it_times_out_a_silent_drone_and_reconnects_it(drone_node: DroneNode, rdb: redis.Redis) -> None:
    drone_node.publish("telem", messages.telemetry("quiet01"))
    wait_record(rdb, "quiet01", lambda r: r["state"] == "ready", "ready")
    started = time.monotonic()
    rec = wait_record(rdb, "quiet01", lambda r: r["state"] == "unknown", "unknown after the timeout", 10)
    assert time.monotonic() - started >= 1.0
    assert rec["timedOut"] is True
    drone_node.publish("telem", messages.telemetry("quiet01"))
    wait_record(rdb, "quiet01", lambda r: r["state"] == "ready" and not r["timedOut"], "ready again")


def test_it_attaches_a_sensor_and_removes_it_after_its_timeout(
    drone_node: DroneNode, rdb: redis.Redis
) -> None:
    events = Subscriber(rdb, keys.EVENTS)
    try:
        time.sleep(0.2)
        drone_node.publish("telem", messages.telemetry("sens01"))
        drone_node.publish("sensors", messages.sensor("sens01", "temperature", 21.5))
        rec = wait_record(rdb, "sens01", lambda r: len(r["sensors"]) == 1, "a temperature sensor")
        assert rec["sensors"][0]["type"] == "temperature"
        assert rec["sensors"][0]["value"] == 21.5
        lost = events.wait(
            lambda e: e["event"] == "SensorLost" and e["drone_id"] == "sens01", "SensorLost", 10
        )
        assert lost["sensor_type"] == "temperature"
        assert present(record(rdb, "sens01"))["sensors"] == []
    finally:
        events.close()


def test_a_sensor_lost_by_a_mission_drone_goes_to_the_missions_end_stream(
    drone_node: DroneNode, client: FleetClient, rdb: redis.Redis
) -> None:
    drone_node.publish("telem", messages.telemetry("sens02"))
    wait_record(rdb, "sens02", lambda r: r["state"] == "ready", "ready")
    client.assign_mission("sens02", "m-sens")
    drone_node.publish("sensors", messages.sensor("sens02", "temperature", 21.5))
    wait_record(rdb, "sens02", lambda r: len(r["sensors"]) == 1, "a temperature sensor")

    def lost() -> list[Any]:
        drone_node.publish("telem", messages.telemetry("sens02"))  # the drone speaks; the sensor does not
        return client.read_end_requests("m-sens", timeout_s=0.3)[0]

    requests = wait_for(lost, 10, "the sensor lost on the mission's stream")
    assert [(r.drone_id, r.cause, r.detail, r.sensor_type) for r in requests] == [
        ("sens02", "sensor", "temperature sensor lost", "temperature")
    ]
    assert 0 < rdb.ttl(keys.mission_end("m-sens")) <= keys.MISSION_END_TTL_S
    client.release_mission("sens02", "m-sens")


def test_the_command_pump_publishes_what_the_client_sent(
    drone_node: DroneNode, client: FleetClient, bridge_db: Path, rdb: redis.Redis
) -> None:
    drone_node.publish("telem", messages.telemetry("cmd01"))
    wait_record(rdb, "cmd01", lambda r: r["state"] == "ready", "ready")
    cmd_id = client.send_command("cmd01", {"mode": "action", "cmd": "takeoff", "alt": 3.0}, ALICE)
    sent = wait_for(lambda: drone_node.commands_for("cmd01"), 10, "the command on the cmd topic")[0]
    assert sent["cmdId"] == cmd_id
    assert (sent["cmd"], sent["mode"], sent["alt"]) == ("takeoff", "action", 3.0)
    assert abs(sent["timestamp"] - time.time() * 1000) < 10_000
    rows = wait_rows(
        bridge_db,
        "SELECT text, source_kind, source_name FROM fleet_eventlog WHERE drone_id = ? AND text LIKE 'Sent%'",
        "cmd01",
        count=1,
    )
    assert rows[0] == ("Sent takeoff with altitude 3.0m (by user alice)", "user", "alice")


def test_ids_that_cannot_be_written_to_redis_are_dropped_and_the_bridge_goes_on(
    drone_node: DroneNode, client: FleetClient, rdb: redis.Redis, bridge: BridgeProcess
) -> None:
    """A lone surrogate in a queued command (pushed to Redis past the API) or in a drone's status:
    the bridge's Redis writer would die naming a channel after it."""
    drone_node.publish("telem", messages.telemetry("sur01"))
    wait_record(rdb, "sur01", lambda r: r["state"] == "ready", "ready")
    before = client.counters()
    message = {"droneId": "sur01", "timestamp": int(time.time() * 1000), "mode": "action", "cmd": "arm"}
    for cmd_id in ("\ud800", "ok\udfff"):
        envelope = {"message": {**message, "cmdId": cmd_id}, "source": {"kind": "user", "name": "x"}}
        rdb.lpush(keys.COMMANDS, json.dumps(envelope))  # json escapes it: what a local user could push
    status = messages.status("sur01", command="arm", cmdId="\ud800", state="success")
    drone_node.publish("status", json.dumps(status))
    cmd_id = client.send_command("sur01", {"mode": "action", "cmd": "arm"}, ALICE)
    wait_for(
        lambda: [c for c in drone_node.commands_for("sur01") if c["cmdId"] == cmd_id], 10, "a valid command"
    )

    def counted() -> dict[str, int] | None:
        now = client.counters()
        delta = {k: now.get(k, 0) - before.get(k, 0) for k in now}
        done = (
            delta.get("dropped.command.invalid_text") == 2 and delta.get("dropped.status.invalid_text") == 1
        )
        return delta if done else None

    wait_for(counted, 10, "the three drops counted")
    assert [c["cmdId"] for c in drone_node.commands_for("sur01")] == [cmd_id]
    assert bridge.proc.poll() is None
    drone_node.publish("telem", messages.telemetry("sur01", heading=42.0))
    wait_for(lambda: json.loads(rdb.get(keys.telem("sur01")) or "{}").get("heading") == 42.0, 10, "writes")


def _answer_like_an_agent(drone_node: DroneNode) -> None:
    def answer(command: dict) -> None:
        drone_id, cmd, cmd_id = command["droneId"], command["cmd"], command["cmdId"]
        if drone_id != "wait01":
            return
        if cmd == "takeoff":
            drone_node.publish("status", messages.status(drone_id, command=cmd, cmdId=cmd_id, state="start"))
            time.sleep(0.3)
            drone_node.publish("status", messages.status(drone_id, command=cmd, cmdId=cmd_id, state="finish"))
        else:
            drone_node.publish(
                "status",
                messages.status(drone_id, command=cmd, cmdId=cmd_id, state="failure", reason="disarmed"),
            )

    drone_node.on_command = answer


def test_send_and_wait_returns_the_first_and_the_terminal_status(
    drone_node: DroneNode, client: FleetClient, rdb
) -> None:
    drone_node.publish("telem", messages.telemetry("wait01"))
    wait_record(rdb, "wait01", lambda r: r["state"] == "ready", "ready")
    _answer_like_an_agent(drone_node)
    try:
        body = {"mode": "action", "cmd": "takeoff", "alt": 3.0}
        cmd_id, first = client.send_and_wait("wait01", body, ALICE, until="start", timeout_s=10)
        assert first is not None and first["state"] == "start" and first["cmdId"] == cmd_id
        assert first["terminal"] is False
        cmd_id, last = client.send_and_wait("wait01", body, ALICE, until="end", timeout_s=10)
        assert last is not None and last["state"] == "finish" and last["terminal"] is True
        _, failed = client.send_and_wait("wait01", {"mode": "action", "cmd": "land"}, ALICE, "end", 10)
        assert failed is not None and (failed["state"], failed["reason"]) == ("failure", "disarmed")
    finally:
        drone_node.on_command = None


def test_two_clients_with_the_same_cmd_id_for_two_drones_each_get_their_own_statuses(
    drone_node: DroneNode, client: FleetClient, rdb
) -> None:
    # Integrators number their commands from 1: the statuses of drone A's "1" must never answer B's.
    for drone_id in ("same01", "same02"):
        drone_node.publish("telem", messages.telemetry(drone_id))
        wait_record(rdb, drone_id, lambda r: r["state"] == "ready", "ready")

    def answer(command: dict) -> None:
        drone_id, cmd_id = command["droneId"], command["cmdId"]
        if drone_id == "same01":
            time.sleep(0.3)  # the other drone answers first, on the same cmdId
            success = messages.status(drone_id, command="arm", cmdId=cmd_id, state="success")
            drone_node.publish("status", success)
        elif drone_id == "same02":
            failure = messages.status(drone_id, command="arm", cmdId=cmd_id, state="failure", reason="no gps")
            drone_node.publish("status", failure)

    drone_node.on_command = answer
    results: dict[str, Any] = {}

    def send(drone_id: str) -> None:
        body = {"mode": "action", "cmd": "arm", "cmdId": "1"}
        results[drone_id] = client.send_and_wait(drone_id, body, ALICE, until="end", timeout_s=10)

    try:
        threads = [threading.Thread(target=send, args=(d,)) for d in ("same01", "same02")]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(15)
    finally:
        drone_node.on_command = None
    first, second = results["same01"][1], results["same02"][1]
    assert (first["droneId"], first["state"]) == ("same01", "success")
    assert (second["droneId"], second["state"], second["reason"]) == ("same02", "failure", "no gps")


def test_an_admin_forgets_a_timed_out_drone_and_its_next_message_registers_it_anew(
    drone_node: DroneNode, client: FleetClient, rdb: redis.Redis, bridge_db: Path
) -> None:
    drone_node.publish("telem", messages.telemetry("gone01"))
    wait_record(rdb, "gone01", lambda r: r["state"] == "ready", "ready")
    with pytest.raises(DroneNotForgettable, match="still sending"):
        client.forget_drone("gone01", ALICE)
    wait_record(rdb, "gone01", lambda r: r["timedOut"], "timed out", 10)
    events = Subscriber(rdb, keys.EVENTS)
    try:
        client.forget_drone("gone01", ALICE)
        forgotten = events.wait(lambda e: e["event"] == "DroneForgotten", "the DroneForgotten event")
    finally:
        events.close()
    assert forgotten["source"] == {"kind": "user", "name": "alice", "missionId": None}
    assert record(rdb, "gone01") is None  # already gone when the event went out
    assert rdb.get(keys.telem("gone01")) is None
    assert "gone01" not in rdb.smembers(keys.DRONES)
    assert client.drone("gone01") is None
    with pytest.raises(DroneNotFound):
        client.forget_drone("gone01", ALICE)
    audit = "SELECT text, source_kind, source_name FROM fleet_eventlog WHERE drone_id = 'gone01'"
    wait_rows(bridge_db, audit + " AND text LIKE 'Forgotten%'", count=1)
    drone_node.publish("telem", messages.telemetry("gone01"))
    wait_record(rdb, "gone01", lambda r: r["state"] == "ready", "registered again")
    assert "gone01" in rdb.smembers(keys.DRONES)  # the writer knows it is new again
    assert len(wait_rows(bridge_db, audit + " AND text = 'Registered'", count=2)) == 2
    assert ("Forgotten (by user alice)", "user", "alice") in db_rows(bridge_db, audit)


def test_a_mission_drone_in_error_fires_the_mission_end_hook(
    drone_node: DroneNode, client: FleetClient, rdb: redis.Redis, bridge_db: Path
) -> None:
    drone_node.publish("telem", messages.telemetry("mis01"))
    wait_record(rdb, "mis01", lambda r: r["state"] == "ready", "ready")
    client.assign_mission("mis01", "m-42")
    assert present(record(rdb, "mis01"))["mission"] == "m-42"
    with pytest.raises(DroneNotAssignable):
        client.assign_mission("mis01", "m-other")
    drone_node.publish("telem", messages.telemetry("mis01", heading=1.0))
    wait_rows(
        bridge_db,
        "SELECT id FROM fleet_telemetrysample WHERE drone_id = ? AND mission_id = ?",
        "mis01",
        "m-42",
        count=1,
    )
    events = Subscriber(rdb, keys.EVENTS)
    try:
        time.sleep(0.2)
        drone_node.publish("telem", messages.telemetry("mis01", healthFail=["gyrometer"]))
        ended = events.wait(
            lambda e: e["event"] == "MissionEndRequested" and e["drone_id"] == "mis01", "mission end"
        )
    finally:
        events.close()
    assert (ended["mission_id"], ended["cause"]) == ("m-42", "drone_error")
    calls = wait_for(lambda: rdb.lrange(hooks.CALLS_KEY, 0, -1), 10, "the hook to be called")
    assert [json.loads(c)["mission_id"] for c in calls] == ["m-42"]
    requests, last = client.read_end_requests("m-42", timeout_s=5)  # on the mission's stream too
    assert [(r.drone_id, r.cause, r.detail) for r in requests] == [("mis01", "drone_error", ended["detail"])]
    assert client.read_end_requests("m-42", last, timeout_s=0) == ([], last)
    client.release_mission("mis01", "m-42")
    assert present(record(rdb, "mis01"))["mission"] is None


def test_it_publishes_the_ground_heartbeat(drone_node: DroneNode, rdb: redis.Redis) -> None:
    count = len(drone_node.heartbeats)
    wait_for(lambda: len(drone_node.heartbeats) >= count + 3, 10, "three heartbeats")
    beat = json.loads(drone_node.heartbeats[-1])
    validate("heartbeat", beat)
    assert abs(beat["timestamp"] - time.time() * 1000) < 5000
    assert rdb.ttl(keys.ALIVE) > 0


def test_it_refuses_a_command_for_a_drone_it_does_not_know_through_the_client(client: FleetClient) -> None:
    from fleet.domain.errors import DroneNotFound

    with pytest.raises(DroneNotFound):
        client.send_command("nobody", {"mode": "action", "cmd": "arm"}, ALICE)
