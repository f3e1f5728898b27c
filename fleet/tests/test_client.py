"""The fleet client's own checks, against real Redis with no bridge running."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest
import redis

from agent.protocol import ProtocolError
from fleet.bridge import keys
from fleet.client import BridgeTimeout, FleetClient
from fleet.domain.drone import Drone, DroneState
from fleet.domain.errors import DroneAssignedToMission, DroneNotFound, DroneTimedOut
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.tests import messages
from fleet.tests.support import store_drone
from tests.support.present import stored_json

ALICE = CommandSource(SourceKind.USER, "alice")


@pytest.fixture
def client(bridge_redis_url: str) -> Iterator[FleetClient]:
    client = FleetClient(bridge_redis_url, settings=FleetSettings(drone_timeout_ms=5000))
    client.redis.flushdb()
    yield client
    client.redis.flushdb()


def _ready(drone_id: str, **fields: Any) -> Drone:
    telem = messages.telemetry(drone_id)
    return Drone(drone_id, registered_ms=telem["timestamp"], last_message_ms=1, telemetry=telem,
                 state=DroneState.READY, **fields)  # fmt: skip


def test_it_rejects_a_malformed_body_before_looking_at_the_drone(client: FleetClient) -> None:
    with pytest.raises(ProtocolError) as caught:
        client.send_command("d1", {"mode": "action", "cmd": "takeoff", "altitude": 3}, ALICE)
    assert "altitude" in caught.value.errors
    assert client.redis.llen(keys.COMMANDS) == 0


def test_it_raises_not_found_for_a_drone_never_seen(client: FleetClient) -> None:
    with pytest.raises(DroneNotFound):
        client.send_command("ghost", {"mode": "action", "cmd": "arm"}, ALICE)


def test_the_latest_telemetry_key_keeps_a_drone_alive_whose_record_is_old(client: FleetClient) -> None:
    from agent.protocol import codec

    store_drone(client.redis, _ready("d1"), received_ms=codec.now_ms())
    view = client.drone("d1")
    assert view is not None and (view.drone.last_message_ms or 0) > 1
    assert view.telemetry is not None and "receivedMs" not in view.telemetry
    cmd_id = client.send_command("d1", {"mode": "action", "cmd": "arm"}, ALICE)
    queued = stored_json(client.redis.rpop(keys.COMMANDS))
    assert queued["message"]["cmdId"] == cmd_id and queued["message"]["droneId"] == "d1"
    assert queued["source"] == {"kind": "user", "name": "alice", "missionId": None}
    assert [v.drone.drone_id for v in client.drones()] == ["d1"]


def test_it_refuses_a_drone_silent_for_longer_than_the_timeout_even_before_the_monitor(
    client: FleetClient,
) -> None:
    store_drone(client.redis, _ready("d1"), received_ms=1000)
    with pytest.raises(DroneTimedOut):
        client.send_command("d1", {"mode": "action", "cmd": "arm"}, ALICE)


def test_it_refuses_a_mission_drone_to_anyone_else_but_always_sends_return(client: FleetClient) -> None:
    from agent.protocol import codec

    store_drone(client.redis, _ready("d1", mission_id="m1"), received_ms=codec.now_ms())
    with pytest.raises(DroneAssignedToMission):
        client.send_command("d1", {"mode": "action", "cmd": "arm"}, ALICE)
    client.send_command("d1", {"mode": "action", "cmd": "return"}, ALICE)
    assert client.redis.llen(keys.COMMANDS) == 1


def test_wait_and_mission_requests_time_out_without_a_bridge(client: FleetClient) -> None:
    assert client.bridge_alive() is False
    assert client.next_telemetry("d1", 0.2) is None
    with pytest.raises(BridgeTimeout):
        client.assign_mission("d1", "m1", timeout_s=1)
    assert client.counters() == {}


def test_send_and_wait_refuses_an_unknown_phase(client: FleetClient) -> None:
    with pytest.raises(ValueError, match="until"):
        client.send_and_wait("d1", {"mode": "action", "cmd": "arm"}, ALICE, "later", 1)  # type: ignore[arg-type]


def test_bridge_redis_is_real(client: FleetClient) -> None:
    assert isinstance(client.redis, redis.Redis) and client.redis.ping()


def test_a_wait_longer_than_the_redis_socket_timeout_ends_in_none_not_an_error(client: FleetClient) -> None:
    """redis-py's sockets time out after 5 s: a 6 s wait must still just end without a status."""
    from agent.protocol import codec

    store_drone(client.redis, _ready("d1"), received_ms=codec.now_ms())
    started = time.monotonic()
    cmd_id, status = client.send_and_wait("d1", {"mode": "action", "cmd": "arm"}, ALICE, "start", 6)
    assert status is None
    assert 6 <= time.monotonic() - started < 30  # it waited its timeout, and ended
    queued = stored_json(client.redis.lindex(keys.COMMANDS, 0))
    assert queued["message"]["cmdId"] == cmd_id and queued["reply"] is True


def test_send_and_wait_returns_the_statuses_from_the_reply_list_in_order(client: FleetClient) -> None:
    from agent.protocol import codec
    from fleet.tests.api_support import FakeBridgeEnd

    store_drone(client.redis, _ready("d1"), received_ms=codec.now_ms())
    bridge = FakeBridgeEnd(client.redis)  # RPUSHes its statuses as the bridge does
    bridge.answer([("start", False), ("finish", True)])
    cmd_id, status = client.send_and_wait("d1", {"mode": "action", "cmd": "arm"}, ALICE, "end", 5)
    bridge.join()
    assert status is not None
    assert (status["state"], status["terminal"], status["cmdId"]) == ("finish", True, cmd_id)
    assert client.redis.lrange(keys.cmd_reply("d1", cmd_id), 0, -1) == []  # "start" was read first
    bridge.answer([("start", False), ("finish", True)])
    cmd_id, status = client.send_and_wait("d1", {"mode": "action", "cmd": "arm"}, ALICE, "start", 5)
    bridge.join()
    assert status is not None
    assert (status["state"], status["terminal"]) == ("start", False)


def test_a_reused_cmd_id_never_returns_the_earlier_commands_statuses(client: FleetClient) -> None:
    from agent.protocol import codec

    store_drone(client.redis, _ready("d1"), received_ms=codec.now_ms())
    stale = json.dumps({"state": "success", "terminal": True, "cmdId": "again"})
    client.redis.rpush(keys.cmd_reply("d1", "again"), stale)  # left by a first command with this cmdId
    body = {"mode": "action", "cmd": "arm", "cmdId": "again"}
    assert client.send_and_wait("d1", body, ALICE, "start", 1) == ("again", None)  # no bridge: nothing new


def test_require_bridge_refuses_to_queue_a_command_nobody_would_send(client: FleetClient) -> None:
    from agent.protocol import codec
    from fleet.client import BridgeNotRunning

    store_drone(client.redis, _ready("d1"), received_ms=codec.now_ms())
    for drone_id in ("d1", "ghost"):  # checked before the drone is: 503 comes before 404
        with pytest.raises(BridgeNotRunning):
            client.send_command(drone_id, {"mode": "action", "cmd": "arm"}, ALICE, require_bridge=True)
    assert client.redis.llen(keys.COMMANDS) == 0
    client.redis.set(keys.ALIVE, "bridge", ex=10)
    client.send_command("d1", {"mode": "action", "cmd": "arm"}, ALICE, require_bridge=True)
    assert client.redis.llen(keys.COMMANDS) == 1
