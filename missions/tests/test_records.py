"""A worker's side of the records against the real database and Redis: the writer's batches and
their live events, the recorder's statuses, and the reaper ending a mission whose heartbeat is
gone (and only that one)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from datetime import timedelta
from typing import Any

import pytest
import redis
from django.utils import timezone

from fleet.api.deps import get_fleet_client
from fleet.tests.api_support import FleetSeed
from missions import heartbeat, keys
from missions.engine.api import Cause, MissionStatus
from missions.models import Mission, MissionDrone, MissionEvent, MissionLogLine, MissionTraceStep
from missions.reaper import ORPHAN_GRACE_S, reap
from missions.recorder import MissionRecorder
from missions.writer import RecordWriter
from tests.support.present import stored_json

pytestmark = pytest.mark.django_db(transaction=True, serialized_rollback=True)


@pytest.fixture
def live(fleet_redis: redis.Redis) -> Iterator[Any]:
    """The live channel, subscribed: ``messages()`` gives the events published so far."""
    pubsub = fleet_redis.pubsub(ignore_subscribe_messages=True)
    pubsub.subscribe(keys.LIVE)

    def messages() -> list[dict[str, Any]]:
        """Everything until nothing more came for half a second (an ignored subscribe
        confirmation reads as None too, hence the quiet period rather than the first None)."""
        events, quiet_until = [], time.monotonic() + 0.5
        while time.monotonic() < quiet_until:
            message = pubsub.get_message(timeout=0.1)
            if message is not None:
                events += json.loads(message["data"])
                quiet_until = time.monotonic() + 0.5
        return events

    yield messages
    pubsub.close()


def running(**fields: Any) -> Mission:
    return Mission.objects.create(
        name="m", source="log(1)\n", status="running", started_at=timezone.now(), worker="host:1", **fields
    )


def test_the_writer_batches_a_missions_records_and_publishes_them_after_the_commit(live: Any) -> None:
    mission = running()
    writer = RecordWriter(get_fleet_client().redis)
    recorder = MissionRecorder(mission.id, writer)
    recorder.status(MissionStatus.RUNNING, at_ms=1_000)
    for i in range(50):
        recorder.log(f"line {i}", at_ms=1_000 + i, subroutine="main")
        recorder.trace(at_ms=1_000 + i, line=1 + i, subroutine="main", block_id=None)
    recorder.drones(active=["drone01"], used=["drone01"])
    recorder.plugins([{"id": "relay", "version": "1", "params": {}}])
    recorder.status(MissionStatus.FAILED, at_ms=2_000, cause=Cause.SCRIPT, detail="NameError", line=7)
    assert writer.flush(10)
    mission.refresh_from_db()
    assert (mission.status, mission.cause, mission.detail, mission.line) == (
        "failed",
        "script",
        "NameError",
        7,
    )
    assert mission.ended_at is not None and mission.active_drones == []
    assert [line.text for line in MissionLogLine.objects.filter(mission=mission)] == [
        f"line {i}" for i in range(50)
    ]
    assert MissionTraceStep.objects.filter(mission=mission).count() == 50
    assert list(MissionDrone.objects.filter(mission=mission).values_list("drone_id", flat=True)) == [
        "drone01"
    ]
    kinds = list(MissionEvent.objects.filter(mission=mission).values_list("kind", flat=True))
    assert kinds == ["status", "drones", "plugins", "status"]
    events = live()
    assert [e["kind"] for e in events[:3]] == ["status", "log", "trace"]
    assert [e["kind"] for e in events[-3:]] == ["drones", "plugins", "status"]
    assert events[-1] == {
        "missionId": mission.id, "kind": "status", "atMs": 2_000, "status": "failed", "cause": "script",
        "detail": "NameError", "line": 7,
    }  # fmt: skip
    assert writer.dropped == 0
    writer.stop()


def test_a_final_status_never_overwrites_one_the_reaper_wrote(live: Any) -> None:
    mission = running()
    Mission.objects.filter(pk=mission.id).update(status="failed", cause="unexpected")
    writer = RecordWriter(get_fleet_client().redis)
    MissionRecorder(mission.id, writer).status(MissionStatus.FINISHED, at_ms=5, cause=Cause.SUCCESS)
    writer.stop()
    mission.refresh_from_db()
    assert (mission.status, mission.cause) == ("failed", "unexpected")
    assert not [e for e in live() if e["kind"] == "status"], "nothing published for a refused update"


def test_the_reaper_ends_only_running_missions_whose_heartbeat_is_gone(
    fleet_redis: redis.Redis, live: Any, settings: Any
) -> None:
    long_ago = timezone.now() - timedelta(seconds=settings.FLEETDECK_MISSION_HEARTBEAT_TTL_S + 5)
    dead, beating, young = running(), running(), running()
    Mission.objects.filter(pk__in=[dead.id, beating.id]).update(started_at=long_ago)
    heartbeat.beat(get_fleet_client().redis, beating.id)
    finished = Mission.objects.create(name="f", source="x\n", status="finished", cause="success")
    assert reap(get_fleet_client()) == [dead.id]
    dead.refresh_from_db()
    assert (dead.status, dead.cause) == ("failed", "unexpected")
    assert "host:1" in dead.detail and "no heartbeat" in dead.detail and dead.ended_at is not None
    for other, status in ((beating, "running"), (young, "running"), (finished, "finished")):
        other.refresh_from_db()
        assert other.status == status
    request = stored_json(fleet_redis.lpop(keys.control(dead.id)))
    assert request == {"kind": "cancel", "reason": "unexpected"}, "its worker, if alive, is told to stop"
    assert [e["status"] for e in live() if e["kind"] == "status"] == ["failed"]
    assert reap(get_fleet_client()) == [], "once"


def test_the_reaper_frees_drones_still_working_for_a_mission_that_ended_a_while_ago(
    seed: FleetSeed, fleet_redis: redis.Redis
) -> None:
    """No bridge answers here: the release is attempted and its failure noted in the log."""
    ended = Mission.objects.create(
        name="e", source="x\n", status="cancelled", cause="user",
        ended_at=timezone.now() - timedelta(seconds=ORPHAN_GRACE_S + 1),
    )  # fmt: skip
    recent = Mission.objects.create(name="r", source="x\n", status="finished", ended_at=timezone.now())
    seed.telemetry("drone01")
    seed.assign("drone01", ended.id)
    seed.telemetry("drone02")
    seed.assign("drone02", recent.id)
    assert reap(get_fleet_client()) == []
    texts = list(MissionLogLine.objects.filter(mission=ended).values_list("text", flat=True))
    assert texts[0] == "on_end: drone01 is on the ground, disarmed; nothing to do"
    assert texts[1].startswith("could not release drone01")
    assert not MissionLogLine.objects.filter(mission=recent).exists(), "its engine is releasing it"
