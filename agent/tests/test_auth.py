"""What the agent lets through to its command core: commands signed with its own key, heartbeats
signed by the ground's; everything else counted by reason, never passed on."""

from __future__ import annotations

import json

import pytest

from agent.auth import AgentAuth
from agent.protocol.keystore import new_ed25519_key, new_hmac_key
from agent.protocol.signing import Signer

BEAT = json.dumps({"source": "ground", "timestamp": 1})
ARM = json.dumps({"droneId": "drone01", "timestamp": 1, "mode": "action", "cmd": "arm"})


@pytest.fixture
def keys() -> dict[str, Signer]:
    return {
        "own": Signer(new_hmac_key("drone01")),
        "other": Signer(new_hmac_key("drone02")),
        "ground": Signer(new_ed25519_key("ground")),
    }


def _auth(keys: dict[str, Signer]) -> AgentAuth:
    ground = keys["ground"].key.public()  # type: ignore[attr-defined]
    return AgentAuth("drone01", [keys["own"].key], [ground], window_ms=10_000)  # type: ignore[list-item]


def test_the_grounds_command_and_heartbeat_pass_and_nothing_else(keys: dict[str, Signer]) -> None:
    auth = _auth(keys)
    assert auth.open("command", keys["own"].seal("command", ARM)) == ARM
    assert auth.open("heartbeat", keys["ground"].seal("heartbeat", BEAT)) == BEAT
    refused = [
        ("command", ARM),  # unsigned
        ("command", "garbage"),
        ("heartbeat", BEAT),
        ("heartbeat", keys["own"].seal("heartbeat", BEAT)),  # the drone's own key is not the ground's
        ("command", keys["ground"].seal("command", ARM)),  # nor is the ground's its own: not for it
        ("command", keys["own"].seal("heartbeat", ARM)),  # a heartbeat's signature, on the command topic
    ]
    for kind, data in refused:
        assert auth.open(kind, data) is None, (kind, data)
    assert dict(auth.counters) == {
        "unsigned_command": 2,
        "unsigned_heartbeat": 1,
        "key_mismatch_heartbeat": 1,
        "other_drone": 1,
        "wrong_stream_command": 1,
    }


def test_another_drones_commands_are_counted_without_checking_or_logging_them(
    keys: dict[str, Signer], caplog: pytest.LogCaptureFixture
) -> None:
    auth = _auth(keys)
    for _ in range(3):
        assert auth.open("command", keys["other"].seal("command", ARM)) is None
    assert dict(auth.counters) == {"other_drone": 3}
    assert caplog.records == []


def test_a_replayed_command_is_refused_and_each_reason_logged_once_a_while(
    keys: dict[str, Signer], caplog: pytest.LogCaptureFixture
) -> None:
    auth = _auth(keys)
    sealed = keys["own"].seal("command", ARM)
    assert auth.open("command", sealed) == ARM
    for _ in range(5):
        assert auth.open("command", sealed) is None
    assert auth.counters["replayed_command"] == 5
    assert [r.getMessage() for r in caplog.records if "replayed" in r.getMessage()] == [
        f"drone01 - Refused a command: replayed: command seq {sealed.split()[3]} not after the last "
        f"accepted {sealed.split()[3]}"
    ]
