"""``POST /api/drones/{id}/cmd`` (docs/api.md): every response code, the audit
source, waiting for a status, throttling."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest
import redis
from django.contrib.auth import get_user_model
from rest_framework.test import APIClient

from fleet.api.throttling import CommandRateThrottle
from fleet.bridge import keys
from fleet.tests.api_support import FakeBridgeEnd, FleetSeed, pushed_commands

pytest_plugins = ["fleet.tests.api_fixtures"]
pytestmark = pytest.mark.django_db

ARM = {"mode": "action", "cmd": "arm"}
RETURN = {"mode": "action", "cmd": "return"}
TAKEOFF = {"mode": "action", "cmd": "takeoff", "alt": 5.0}


def _post(client: APIClient, body: Any, drone: str = "drone01", query: str = "") -> Any:
    return client.post(f"/api/drones/{drone}/cmd{query}", body, format="json")


@pytest.fixture
def ready(seed: FleetSeed, bridge_running: redis.Redis) -> FleetSeed:
    seed.telemetry("drone01")
    return seed


def test_a_valid_command_is_submitted_with_a_cmd_id(operator: APIClient, ready: FleetSeed) -> None:
    response = _post(operator, TAKEOFF)
    assert response.status_code == 200, response.content
    cmd_id = response.json()["cmdId"]
    [pushed] = pushed_commands(ready.redis)
    message = pushed["message"]
    assert message["cmdId"] == cmd_id
    assert message["droneId"] == "drone01"
    assert message["cmd"] == "takeoff" and message["alt"] == 5.0
    assert isinstance(message["timestamp"], int)
    assert "status" not in response.json()


def test_the_sender_is_recorded_as_the_user_for_a_session(operator: APIClient, ready: FleetSeed) -> None:
    _post(operator, ARM)
    [pushed] = pushed_commands(ready.redis)
    assert pushed["source"]["kind"] == "user"
    assert pushed["source"]["name"] == "operator"


def test_the_sender_is_recorded_as_a_token_for_a_token_client(
    client_as: Callable[..., APIClient], ready: FleetSeed
) -> None:
    assert _post(client_as("operator", "token"), ARM).status_code == 200
    [pushed] = pushed_commands(ready.redis)
    assert pushed["source"]["kind"] == "token"
    assert pushed["source"]["name"] == "operator"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"mode": "action", "cmd": "fly_away"}, "cmd"),
        ({"mode": "action", "cmd": "goto", "lat": 91.0, "lon": -8.66}, "lat"),
        ({"mode": "action", "cmd": "takeoff", "altitude": 5.0}, "altitude"),
        ({"mode": "action", "cmd": "goto", "lon": -8.66}, "lat"),
        ({"mode": "custom", "cmd": "arm"}, "mode"),
        ({"cmd": "arm"}, "mode"),
        ([ARM], "message"),
    ],
    ids=["unknown command", "latitude out of range", "unknown parameter", "missing parameter",
         "wrong mode", "missing mode", "not an object"],
)  # fmt: skip
def test_a_malformed_command_is_400_naming_the_field(
    operator: APIClient, ready: FleetSeed, body: Any, field: str
) -> None:
    response = _post(operator, body)
    assert response.status_code == 400
    payload = response.json()
    assert payload["code"] == "invalid_command"
    assert field in payload["errors"], payload
    assert pushed_commands(ready.redis) == []


def test_malformed_json_is_400(operator: APIClient, ready: FleetSeed) -> None:
    response = operator.post(
        "/api/drones/drone01/cmd", '{"mode": "action", "cmd": ', content_type="application/json"
    )
    assert response.status_code == 400
    assert response.json()["code"] == "invalid_command"
    assert "invalid JSON" in response.json()["errors"]["message"][0]


def test_a_non_finite_number_is_400(operator: APIClient, ready: FleetSeed) -> None:
    body = '{"mode": "action", "cmd": "takeoff", "alt": NaN}'
    response = operator.post("/api/drones/drone01/cmd", body, content_type="application/json")
    assert response.status_code == 400
    assert pushed_commands(ready.redis) == []


@pytest.mark.parametrize(
    ("raw", "field", "words"),
    [
        (rb'{"mode": "action", "cmd": "arm", "cmdId": "\ud800"}', "cmdId", "lone surrogate"),
        (rb'{"mode": "action", "cmd": "arm", "cmdId": "\udfff-1"}', "cmdId", "lone surrogate"),
        (b'{"mode": "action", "cmd": "arm", "cmdId": "\xed\xa0\x80"}', "message", "not UTF-8"),
        (b'{"mode": "action", "cmd": "land", "cmd": "arm"}', "cmd", "more than once"),
        (b'{"mode": "action", "cmd": "arm", "x": ' + b"[" * 40 + b"]" * 40 + b"}", "x", "levels deep"),
        (b"[" * 995 + b"]" * 995, "message", "levels deep"),
    ],
    ids=["lone high surrogate", "lone low surrogate", "encoded surrogate", "duplicate key",
         "deep nesting in a field", "deep nesting"],
)  # fmt: skip
def test_a_body_some_reader_would_misread_or_choke_on_is_400_and_nothing_is_sent(
    operator: APIClient, ready: FleetSeed, raw: bytes, field: str, words: str
) -> None:
    response = operator.post("/api/drones/drone01/cmd", raw, content_type="application/json")
    assert response.status_code == 400, response.content
    payload = response.json()
    assert payload["code"] == "invalid_command"
    assert field in payload["errors"], payload
    assert words in payload["errors"][field][0], payload
    assert pushed_commands(ready.redis) == []


def test_a_surrogate_pair_is_a_character_and_accepted(operator: APIClient, ready: FleetSeed) -> None:
    raw = rb'{"mode": "action", "cmd": "arm", "cmdId": "\ud83d\ude81"}'
    response = operator.post("/api/drones/drone01/cmd", raw, content_type="application/json")
    assert response.status_code == 200, response.content
    assert pushed_commands(ready.redis)[0]["message"]["cmdId"] == "\U0001f681"


def test_a_form_body_is_415(operator: APIClient, ready: FleetSeed) -> None:
    response = operator.post("/api/drones/drone01/cmd", {"mode": "action", "cmd": "arm"})
    assert response.status_code == 415
    assert response.json()["code"] == "unsupported_media_type"


def test_an_unknown_drone_is_404(operator: APIClient, ready: FleetSeed) -> None:
    response = _post(operator, ARM, drone="drone42")
    assert response.status_code == 404
    assert response.json()["code"] == "drone_not_found"
    assert response.json()["droneId"] == "drone42"


def test_an_unknown_drone_is_404_even_for_return(operator: APIClient, ready: FleetSeed) -> None:
    assert _post(operator, RETURN, drone="drone42").status_code == 404


def _in_error(seed: FleetSeed) -> None:
    seed.telemetry("drone01", battery=0.03)


def _in_manual(seed: FleetSeed) -> None:
    seed.system("drone01", "start_manual")


def _timed_out(seed: FleetSeed) -> None:
    seed.tick(seed.updater.settings.drone_timeout_ms + 1)


def _on_mission(seed: FleetSeed) -> None:
    seed.assign("drone01", "mission-7")


@pytest.mark.parametrize(
    ("make_state", "code"),
    [
        (_in_error, "drone_error_state"),
        (_in_manual, "drone_manual_mode"),
        (_timed_out, "drone_timed_out"),
        (_on_mission, "drone_assigned_to_mission"),
    ],
    ids=["error state", "manual", "timed out", "mission-assigned"],
)
def test_a_drone_that_cannot_take_the_command_is_409_with_the_reason(
    operator: APIClient, ready: FleetSeed, make_state: Callable[[FleetSeed], None], code: str
) -> None:
    make_state(ready)
    response = _post(operator, ARM)
    assert response.status_code == 409, response.content
    body = response.json()
    assert body["code"] == code
    assert body["droneId"] == "drone01"
    assert "drone01" in body["detail"]
    assert pushed_commands(ready.redis) == []


@pytest.mark.parametrize("make_state", [_in_error, _in_manual, _timed_out, _on_mission])
def test_return_is_always_accepted(
    operator: APIClient, ready: FleetSeed, make_state: Callable[[FleetSeed], None]
) -> None:
    make_state(ready)
    response = _post(operator, RETURN)
    assert response.status_code == 200, response.content
    assert pushed_commands(ready.redis)[0]["message"]["cmd"] == "return"


def test_the_error_state_conflict_lists_the_errors(operator: APIClient, ready: FleetSeed) -> None:
    _in_error(ready)
    assert _post(operator, ARM).json()["errors"] == ["critical_battery"]


def test_a_stopped_bridge_is_503(operator: APIClient, ready: FleetSeed) -> None:
    ready.redis.delete(keys.ALIVE)
    response = _post(operator, ARM)
    assert response.status_code == 503
    assert response.json()["code"] == "bridge_not_running"
    assert "`./fleetdeck run` it is restarted" in response.json()["detail"]  # what the operator can do
    assert pushed_commands(ready.redis) == []


def test_a_malformed_command_is_400_even_when_the_bridge_is_down(
    operator: APIClient, ready: FleetSeed
) -> None:
    ready.redis.delete(keys.ALIVE)
    assert _post(operator, {"mode": "action", "cmd": "nope"}).status_code == 400


def test_wait_start_returns_the_first_status(operator: APIClient, ready: FleetSeed) -> None:
    bridge = FakeBridgeEnd(ready.redis)
    bridge.answer([("start", False), ("finish", True)])
    response = _post(operator, TAKEOFF, query="?wait=start&timeout=5")
    bridge.join()
    assert response.status_code == 200, response.content
    body = response.json()
    assert body["status"]["state"] == "start"
    assert body["status"]["cmdId"] == body["cmdId"] == bridge.received[0]["message"]["cmdId"]


def test_wait_end_returns_the_terminal_status(operator: APIClient, ready: FleetSeed) -> None:
    bridge = FakeBridgeEnd(ready.redis)
    bridge.answer([("start", False), ("failure", True)])
    response = _post(operator, TAKEOFF, query="?wait=end&timeout=5")
    bridge.join()
    assert response.status_code == 200
    assert response.json()["status"]["state"] == "failure"
    assert response.json()["status"]["terminal"] is True


def test_wait_without_an_answer_returns_a_null_status(operator: APIClient, ready: FleetSeed) -> None:
    response = _post(operator, ARM, query="?wait=end&timeout=0.2")
    assert response.status_code == 200
    assert response.json()["status"] is None
    assert response.json()["cmdId"] == pushed_commands(ready.redis)[0]["message"]["cmdId"]


@pytest.mark.parametrize(
    ("query", "field"),
    [("?wait=forever", "wait"), ("?wait=end&timeout=-1", "timeout"), ("?wait=end&timeout=3600", "timeout"),
     ("?wiat=end", "wiat"), ("?wait=", "wait"), ("?wait=end&timeout=", "timeout")],
)  # fmt: skip
def test_bad_wait_parameters_are_400(operator: APIClient, ready: FleetSeed, query: str, field: str) -> None:
    response = _post(operator, ARM, query=query)
    assert response.status_code == 400
    assert field in response.json()["errors"]
    assert pushed_commands(ready.redis) == []


def test_commands_are_throttled_per_user(
    operator: APIClient, client_as: Callable[..., APIClient], ready: FleetSeed, monkeypatch: Any
) -> None:
    # DRF reads the rates into the class when it is imported: set them where it reads them.
    monkeypatch.setattr(CommandRateThrottle, "THROTTLE_RATES", {"drone-commands": "3/minute"})
    codes = [_post(operator, ARM).status_code for _ in range(4)]
    assert codes == [200, 200, 200, 429]
    throttled = _post(operator, ARM)
    assert throttled.json()["code"] == "throttled"
    assert int(throttled["Retry-After"]) > 0
    assert len(pushed_commands(ready.redis)) == 3
    assert _post(client_as("admin"), ARM).status_code == 200  # another user has their own budget
    assert operator.get("/api/drones").status_code == 200  # reads are not throttled


def test_the_default_rate_allows_a_burst_of_commands(operator: APIClient, ready: FleetSeed) -> None:
    codes = {_post(operator, ARM).status_code for _ in range(10)}
    assert codes == {200}


def test_a_user_cannot_pose_as_the_mission_holding_the_drone(operator: APIClient, ready: FleetSeed) -> None:
    _on_mission(ready)
    response = _post(operator, {**ARM, "missionId": "mission-7"})
    assert response.status_code == 400  # not a protocol field: the source comes from the login
    assert "missionId" in response.json()["errors"]


def test_the_throttle_window_is_shared_by_every_web_process(
    operator: APIClient, ready: FleetSeed, monkeypatch: Any
) -> None:
    monkeypatch.setattr(CommandRateThrottle, "THROTTLE_RATES", {"drone-commands": "3/minute"})
    assert _post(operator, ARM).status_code == 200
    user_id = get_user_model().objects.get(username="operator").pk
    window = keys.throttle(f"user:{user_id}")
    assert ready.redis.zcard(window) == 1  # in Redis, where every web process looks
    now_ms = int(ready.redis.time()[0] * 1000)
    ready.redis.zadd(window, {"other-process-1": now_ms, "other-process-2": now_ms})  # as another would
    throttled = _post(operator, ARM)
    assert throttled.status_code == 429
    assert 1 <= int(throttled["Retry-After"]) <= 60
    assert len(pushed_commands(ready.redis)) == 1


def test_the_throttle_window_slides(operator: APIClient, ready: FleetSeed, monkeypatch: Any) -> None:
    monkeypatch.setattr(CommandRateThrottle, "THROTTLE_RATES", {"drone-commands": "2/second"})
    assert [_post(operator, ARM).status_code for _ in range(3)] == [200, 200, 429]
    time.sleep(1.1)  # both entries are older than the window now
    assert _post(operator, ARM).status_code == 200


def test_the_throttle_without_redis_is_503_not_a_free_pass(
    operator: APIClient, ready: FleetSeed, settings: Any, free_port: Any
) -> None:
    settings.REDIS_URL = f"redis://127.0.0.1:{free_port('tcp')}/0"
    response = _post(operator, ARM)
    assert response.status_code == 503
    assert response.json()["code"] == "live_state_unavailable"
