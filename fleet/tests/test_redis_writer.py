"""The bridge's Redis writer against a real Redis: what one pipeline leaves in Redis and on its
channels, and how a refused write is counted."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest
import redis

from fleet.bridge import batch as telemetry_batch
from fleet.bridge import keys
from fleet.bridge.counters import Counters
from fleet.bridge.redis_writer import RedisWriter
from tests.support.present import stored_json


@pytest.fixture
def clean(rdb: redis.Redis) -> Iterator[redis.Redis]:
    rdb.flushdb()
    yield rdb
    rdb.flushdb()


def telemetry(drone_id: str, seq: int) -> str:
    return json.dumps({"droneId": drone_id, "timestamp": seq, "seq": seq})


def messages(pubsub: redis.client.PubSub, count: int, timeout_s: float = 5.0) -> list[tuple[str, str]]:
    got: list[tuple[str, str]] = []
    deadline = time.monotonic() + timeout_s
    while len(got) < count and time.monotonic() < deadline:
        message = pubsub.get_message(timeout=0.1)
        if message is not None and message["type"] in ("message", "pmessage"):
            got.append((message["channel"], message["data"]))
    return got


def test_one_batch_sets_the_newest_telemetry_and_publishes_every_message(clean: redis.Redis) -> None:
    pubsub = clean.pubsub(ignore_subscribe_messages=True)
    pubsub.psubscribe("fd:telem:*")
    pubsub.subscribe(keys.TELEMETRY_BATCH)
    time.sleep(0.1)
    counters = Counters()
    writer = RedisWriter(clean, counters)
    pubsub.subscribe(keys.EVENTS)
    time.sleep(0.1)
    sent = [("a1", telemetry("a1", 1)), ("b2", telemetry("b2", 2)), ("a1", telemetry("a1", 3))]
    ops: list[tuple[Any, ...]] = [
        ("telem", drone_id, raw, 1000 + i) for i, (drone_id, raw) in enumerate(sent)
    ]
    ops[1:1] = [
        ("record", "c3", '{"droneId":"c3"}'),
        ("pub", keys.EVENTS, "e1"),
        ("reply", "fd:reply:r1", "ok"),
    ]
    ops.append(("pub", keys.EVENTS, "e2"))
    writer._write(ops)

    got = messages(pubsub, 6)
    assert [raw for channel, raw in got if channel == keys.EVENTS] == ["e1", "e2"]
    assert clean.get(keys.record("c3")) == '{"droneId":"c3"}'
    assert clean.lrange("fd:reply:r1", 0, -1) == ["ok"]
    assert 0 < clean.ttl("fd:reply:r1") <= 60
    per_drone = [(channel, raw) for channel, raw in got if channel.startswith("fd:telem:")]
    assert per_drone == [(keys.telem_channel(d), raw) for d, raw in sent]
    [batch] = [raw for channel, raw in got if channel == keys.TELEMETRY_BATCH]
    assert list(telemetry_batch.decode(batch)) == sent
    assert stored_json(clean.get(keys.telem("a1"))) == {**json.loads(sent[2][1]), "receivedMs": 1002}
    assert stored_json(clean.get(keys.telem("b2"))) == {**json.loads(sent[1][1]), "receivedMs": 1001}
    assert clean.smembers(keys.DRONES) == {"a1", "b2", "c3"}
    assert counters.totals() == {"written.telemetry": 3}
    pubsub.close()


@pytest.fixture
def no_eval_client(clean: redis.Redis) -> Iterator[redis.Redis]:
    """A connection whose Redis user may do everything but run scripts."""
    user = "fd-test-no-eval"
    clean.execute_command("ACL", "SETUSER", user, "reset", "on", ">pw", "~*", "&*", "+@all", "-eval")
    kwargs = clean.connection_pool.connection_kwargs
    client = redis.Redis(
        host=kwargs["host"], port=kwargs["port"], db=kwargs.get("db", 0), username=user, password="pw",
        decode_responses=True,
    )  # fmt: skip
    yield client
    client.close()
    clean.execute_command("ACL", "DELUSER", user)


def test_a_refused_telemetry_write_counts_every_message_it_carried(
    clean: redis.Redis, no_eval_client: redis.Redis
) -> None:
    """Redis refusing the batch's script: every operation it carried is counted as dropped, none as
    written, and the writes outside it (counters, replies) still happen."""
    counters = Counters()
    writer = RedisWriter(no_eval_client, counters)
    writer._write(
        [
            ("telem", "c3", telemetry("c3", 1), 1),
            ("telem", "c3", telemetry("c3", 2), 2),
            ("record", "c3", '{"droneId":"c3"}'),
            ("hincr", {"x": 1}),
        ]
    )
    totals = counters.totals()
    assert totals.get("dropped.redis_error") == 3  # two telemetry messages and the record
    assert "written.telemetry" not in totals
    assert clean.get(keys.record("c3")) is None
    assert clean.get(keys.telem("c3")) is None
    assert clean.hget(keys.COUNTERS, "x") == "1"  # outside the script: still written


def test_a_forget_between_two_registrations_of_one_batch_keeps_their_order(clean: redis.Redis) -> None:
    writer = RedisWriter(clean, Counters())
    writer.put_record("f1", '{"droneId":"f1","n":1}')
    writer.put_telemetry("f1", telemetry("f1", 1), 1000)
    writer.put_forget("f1")
    writer.put_record("g2", '{"droneId":"g2"}')
    writer.put_forget("g2")
    writer.put_record("f1", '{"droneId":"f1","n":2}')  # it spoke again: registered anew
    writer.start()  # everything above is one batch
    writer.stop()
    assert clean.smembers(keys.DRONES) == {"f1"}
    assert stored_json(clean.get(keys.record("f1")))["n"] == 2
    assert clean.get(keys.telem("f1")) is None  # the latest telemetry went with the first life
    assert clean.get(keys.record("g2")) is None
