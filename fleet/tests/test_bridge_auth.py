"""The bridge trusts only what a known drone signed (agent/protocol/signing.py): a publisher on the
real ROS 2 topics without a drone's key spoofs nothing, registers nothing, replays nothing; and
everything the bridge sends verifies against the keys the drones hold."""

from __future__ import annotations

import json
import secrets
import time
from collections.abc import Callable

import redis

from agent.protocol.keystore import read_key_file, read_keys_of, write_key_file
from agent.protocol.signing import Ed25519VerifyKey, HmacKey, Signer, Verifier
from fleet.bridge import keys
from fleet.client import FleetClient
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.redis_values import text
from fleet.tests import messages
from fleet.tests.support import BridgeProcess, DroneNode, record, wait_for, wait_record
from tests.support.keys import drone_signer, run_keystore
from tests.support.present import present, stored_json

OPERATOR = CommandSource(SourceKind.USER, "operator")
SPOOF = {
    "battery": {"remaining_percent": 0.01, "voltage": 9.0},
    "position": {"lat": 40.6334901, "lon": -8.660815, "alt": 500.0, "relative_alt": 500.0},
}


def _counters(rdb: redis.Redis) -> dict[str, int]:
    return {text(k): int(v) for k, v in rdb.hgetall(keys.COUNTERS).items()}


def _counted(
    rdb: redis.Redis, before: dict[str, int], wanted: dict[str, int]
) -> Callable[[], dict[str, int] | None]:
    """A predicate: every counter of ``wanted`` moved by at least its amount since ``before``."""

    def check() -> dict[str, int] | None:
        now = _counters(rdb)
        delta = {k: now.get(k, 0) - before.get(k, 0) for k in now}
        return delta if all(delta.get(k, 0) >= n for k, n in wanted.items()) else None

    return check


def _register(drone_node: DroneNode, rdb: redis.Redis, drone_id: str) -> None:
    drone_node.publish("telem", messages.telemetry(drone_id))
    wait_record(rdb, drone_id, lambda r: r["state"] == "ready", "registered and ready")


def _attacker(key_id: str) -> Signer:
    """Signs with a key id the ground knows, but a secret it does not."""
    return Signer(HmacKey(key_id, key_id.rpartition("@")[0], secrets.token_bytes(32)))


def test_unsigned_or_forged_telemetry_and_status_of_a_known_drone_change_nothing(
    drone_node: DroneNode, rdb: redis.Redis, bridge: BridgeProcess
) -> None:
    _register(drone_node, rdb, "auth01")
    before = _counters(rdb)
    spoof = json.dumps(messages.telemetry("auth01", **SPOOF))
    manual = json.dumps(messages.status("auth01", component="system", state="start_manual"))
    drone_node.publish_unsigned("telem", spoof)
    drone_node.publish_unsigned("status", manual)
    drone_node.publish_unsigned("telem", _attacker("auth01@1").seal("telemetry", spoof))
    drone_node.publish_unsigned("status", _attacker("auth01@1").seal("status", manual))
    drone_node.publish("telem", messages.telemetry("auth01", heading=7.0))  # the real drone, after

    wanted = {
        "dropped.telemetry.unsigned": 1,
        "dropped.status.unsigned": 1,
        "dropped.telemetry.bad_signature": 1,
        "dropped.status.bad_signature": 1,
    }
    wait_for(_counted(rdb, before, wanted), 10, f"the forgeries counted: {wanted}")
    wait_for(lambda: '"heading": 7.0' in (rdb.get(keys.telem("auth01")) or ""), 10, "the real telemetry")
    rec = record(rdb, "auth01")
    assert rec is not None
    assert rec["state"] == "ready", rec  # not error (1 % battery), not manual
    assert stored_json(rdb.get(keys.telem("auth01")))["position"]["alt"] == 8.2
    output = bridge.output()
    assert "auth01 - dropped status message (unsigned)" not in output  # an unsigned message names no one
    assert "dropped status message (bad_signature)" in output


def test_a_replayed_signed_status_is_dropped(drone_node: DroneNode, rdb: redis.Redis) -> None:
    _register(drone_node, rdb, "auth02")
    signer = drone_signer("auth02")
    start = signer.seal(
        "status", json.dumps(messages.status("auth02", component="system", state="start_manual"))
    )
    stop = signer.seal(
        "status", json.dumps(messages.status("auth02", component="system", state="stop_manual"))
    )
    before = _counters(rdb)
    drone_node.publish_unsigned("status", start)
    wait_record(rdb, "auth02", lambda r: r["state"] == "manual", "manual, as the drone said")
    drone_node.publish_unsigned("status", stop)
    wait_record(rdb, "auth02", lambda r: r["state"] == "ready", "out of manual")
    drone_node.publish_unsigned("status", start)  # recorded and played back
    wait_for(_counted(rdb, before, {"dropped.status.replayed": 1}), 10, "the replay counted")
    drone_node.publish("telem", messages.telemetry("auth02", heading=3.0))
    wait_for(lambda: '"heading": 3.0' in (rdb.get(keys.telem("auth02")) or ""), 10, "later telemetry")
    assert present(record(rdb, "auth02"))["state"] == "ready"


def test_ten_thousand_invented_drones_create_no_fleet_entry_and_real_ones_still_register(
    drone_node: DroneNode, rdb: redis.Redis, bridge: BridgeProcess
) -> None:
    fleet_before = rdb.smembers(keys.DRONES)
    before = _counters(rdb)
    attacker = secrets.token_bytes(32)
    batch = 1000
    started = time.monotonic()
    for start in range(0, 10_000, batch):
        for i in range(start, start + batch):
            drone_id = f"fake{i:05d}"
            body = json.dumps(messages.telemetry(drone_id))
            if i % 2:
                drone_node.publish_unsigned("telem", body)
            else:  # signed, by a key the ground was never given
                signer = Signer(HmacKey(f"{drone_id}@1", drone_id, attacker))
                drone_node.publish_unsigned("telem", signer.seal("telemetry", body))
        half = (start + batch) // 2
        wanted = {"dropped.telemetry.unsigned": half, "dropped.telemetry.unknown_key": half}
        wait_for(_counted(rdb, before, wanted), 30, f"{start + batch} invented drones refused")
    _register(drone_node, rdb, "auth03")
    assert rdb.smembers(keys.DRONES) == fleet_before | {"auth03"}
    assert record(rdb, "fake00000") is None and record(rdb, "fake09999") is None
    flood_s = time.monotonic() - started
    output = bridge.output()
    # One line, then at most one per 5 s however long a busy host makes the flood last.
    assert output.count("dropped telemetry message (unknown_key)") <= 2 + flood_s / 5.0


def test_a_drone_admitted_while_the_bridge_runs_is_known_from_its_next_message(
    drone_node: DroneNode, rdb: redis.Redis
) -> None:
    keystore = run_keystore()
    key = HmacKey("auth04@1", "auth04", secrets.token_bytes(32))
    body = json.dumps(messages.telemetry("auth04"))
    before = _counters(rdb)
    drone_node.publish_unsigned("telem", Signer(key).seal("telemetry", body))
    wait_for(_counted(rdb, before, {"dropped.telemetry.unknown_key": 1}), 10, "refused before admission")
    assert record(rdb, "auth04") is None
    write_key_file(keystore.drone_key("auth04"), [key])  # the admin's `manage.py drone_key create`
    drone_node.publish_unsigned(
        "telem", Signer(key).seal("telemetry", json.dumps(messages.telemetry("auth04")))
    )
    wait_record(rdb, "auth04", lambda r: r["state"] == "ready", "registered once admitted")


def test_a_rotated_key_is_taken_at_once_and_a_retired_one_refused_within_seconds(
    drone_node: DroneNode, rdb: redis.Redis, bridge_redis_url: str
) -> None:
    keystore = run_keystore()
    _register(drone_node, rdb, "auth05")
    old = keystore.drone_keys("auth05")[0]
    new = keystore.rotate_drone_key("auth05")
    new_signer, old_signer = Signer(new), Signer(old)
    drone_node.publish_unsigned(
        "telem", new_signer.seal("telemetry", json.dumps(messages.telemetry("auth05", heading=1.0)))
    )
    wait_for(
        lambda: '"heading": 1.0' in (rdb.get(keys.telem("auth05")) or ""),
        10,
        "telemetry signed by the new key",
    )

    # Commands follow the key the drone last used, so a drone that has its new key obeys.
    client = FleetClient(bridge_redis_url, settings=FleetSettings(drone_timeout_ms=1500))
    cmd_id = client.send_command("auth05", {"mode": "action", "cmd": "arm"}, OPERATOR)
    wait_for(
        lambda: any(c.get("cmdId") == cmd_id for c in drone_node.commands_for("auth05")), 10, "the command"
    )
    envelope = next(e for e in drone_node.command_envelopes if f'"cmdId":"{cmd_id}"' in e)
    opened = Verifier({new.key_id: new}, 10_000).open("command", envelope)
    assert (opened.key.key_id, opened.stream) == ("auth05@2", "command")

    keystore.retire_drone_key("auth05", old.key_id)
    before = _counters(rdb)

    def old_refused() -> dict[str, int] | None:
        body = json.dumps(messages.telemetry("auth05", heading=2.0))
        drone_node.publish_unsigned("telem", old_signer.seal("telemetry", body))
        return _counted(rdb, before, {"dropped.telemetry.unknown_key": 1})()

    wait_for(old_refused, 20, "the retired key refused", interval_s=0.5)
    assert read_key_file(keystore.drone_key("auth05"), "auth05") == [new]


def test_the_heartbeat_is_signed_by_the_ground_and_verifies_with_its_public_key(
    drone_node: DroneNode,
) -> None:
    count = len(drone_node.heartbeat_envelopes)
    wait_for(lambda: len(drone_node.heartbeat_envelopes) > count, 10, "a heartbeat")
    ground = read_keys_of(run_keystore().ground_pub, "ground", Ed25519VerifyKey)
    opened = Verifier({k.key_id: k for k in ground}, 10_000).open(
        "heartbeat", drone_node.heartbeat_envelopes[-1]
    )
    assert opened.key.owner == "ground"
    assert json.loads(opened.body)["source"].startswith("ground")


def test_a_revoked_drone_is_refused_and_commands_to_it_are_not_sent(
    drone_node: DroneNode, rdb: redis.Redis, bridge_redis_url: str
) -> None:
    _register(drone_node, rdb, "auth06")
    run_keystore().revoke_drone("auth06")
    client = FleetClient(bridge_redis_url, settings=FleetSettings(drone_timeout_ms=1500))
    _, status = client.send_and_wait("auth06", {"mode": "action", "cmd": "arm"}, OPERATOR, "end", 15)
    assert status is not None
    assert (status["state"], status["reason"], status["notSent"]) == ("failure", "no_key", True)
    assert drone_node.commands_for("auth06") == []
    before = _counters(rdb)
    signer = Signer(HmacKey("auth06@1", "auth06", b"x" * 32))  # whatever it held: gone from the ground
    drone_node.publish_unsigned("telem", signer.seal("telemetry", json.dumps(messages.telemetry("auth06"))))
    wait_for(_counted(rdb, before, {"dropped.telemetry.unknown_key": 1}), 10, "its messages refused")


def test_a_drones_key_cannot_sign_for_another_drone(drone_node: DroneNode, rdb: redis.Redis) -> None:
    _register(drone_node, rdb, "auth07")
    before = _counters(rdb)
    spoof = json.dumps(messages.telemetry("auth08"))  # auth07's computer, taken, claiming auth08
    drone_node.publish_unsigned("telem", drone_signer("auth07").seal("telemetry", spoof))
    wait_for(_counted(rdb, before, {"dropped.telemetry.key_mismatch": 1}), 10, "the impersonation refused")
    assert record(rdb, "auth08") is None
