"""``/api/missions`` against the real database and Redis, without a worker: what each request
stores, queues and answers, the bad inputs it refuses, and who may do what."""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
import redis
from django.core.files.uploadedfile import SimpleUploadedFile
from django.utils import timezone
from rest_framework.test import APIClient

from accounts.roles import Role
from fleet.models import TelemetrySample
from missions import dispatch, keys, runner
from missions.models import Mission, MissionDrone, MissionLogLine, MissionTraceStep
from missions.tests.conftest import queued

pytestmark = pytest.mark.django_db(transaction=True, serialized_rollback=True)

SOURCE = "log('hello')\n"


@pytest.fixture
def ground(fleet_redis: redis.Redis, broker: redis.Redis) -> redis.Redis:
    """Redis for the API's live events and control requests, and the empty test broker."""
    return broker


def launch(client: APIClient, **body: Any) -> Any:
    return client.post("/api/missions", {"source": SOURCE, **body}, format="json")


def test_an_operator_launches_a_mission_that_is_stored_pending_and_queued_once(
    operator: APIClient, ground: redis.Redis
) -> None:
    reply = launch(operator, name="survey", on_end="return")
    assert reply.status_code == 201, reply.json()
    body = reply.json()
    assert body["status"] == "pending" and body["name"] == "survey" and body["onEnd"] == "return"
    assert body["author"] == "operator" and body["source"] == SOURCE
    assert reply["Location"] == f"/api/missions/{body['id']}"
    assert [e["kind"] for e in body["events"]] == ["status"] and body["events"][0]["status"] == "pending"
    assert queued(ground) == [body["id"]]


def test_a_py_upload_is_launched_under_its_file_name(operator: APIClient, ground: redis.Redis) -> None:
    upload = SimpleUploadedFile("patrol.py", SOURCE.encode(), content_type="text/x-python")
    reply = operator.post("/api/missions", {"file": upload, "on_end": "land"}, format="multipart")
    assert reply.status_code == 201, reply.json()
    assert reply.json()["name"] == "patrol" and reply.json()["onEnd"] == "land"
    assert reply.json()["source"] == SOURCE


def test_a_syntax_error_is_refused_with_line_and_column_and_nothing_is_stored_or_queued(
    operator: APIClient, ground: redis.Redis
) -> None:
    reply = operator.post("/api/missions", {"source": "log('a')\nif True\n    log('b')\n"}, format="json")
    assert reply.status_code == 400
    body = reply.json()
    assert body["code"] == "invalid_source"
    assert body["problems"][0]["line"] == 2 and body["problems"][0]["column"] >= 7
    assert "line 2" in body["detail"]
    assert Mission.objects.count() == 0 and queued(ground) == []


def test_code_the_sandbox_forbids_is_refused_at_upload(operator: APIClient, ground: redis.Redis) -> None:
    reply = operator.post("/api/missions", {"source": "x = ().__class__\n"}, format="json")
    assert reply.status_code == 400 and reply.json()["problems"][0]["kind"] == "security"
    assert Mission.objects.count() == 0


def test_a_non_utf8_upload_is_refused_naming_the_byte(operator: APIClient, ground: redis.Redis) -> None:
    upload = SimpleUploadedFile("bad.py", b"log('caf\xe9')\n")
    reply = operator.post("/api/missions", {"file": upload}, format="multipart")
    assert reply.status_code == 400
    assert reply.json()["errors"]["file"] == ["not UTF-8 text: byte 0xe9 at offset 8"]
    assert Mission.objects.count() == 0 and queued(ground) == []


def test_an_oversize_source_is_refused(operator: APIClient, ground: redis.Redis, settings: Any) -> None:
    settings.FLEETDECK_MISSION_MAX_SOURCE_BYTES = 1024
    reply = operator.post("/api/missions", {"source": "#" * 1025}, format="json")
    assert reply.status_code == 400 and "1024-byte limit" in reply.json()["errors"]["source"][0]
    upload = SimpleUploadedFile("big.py", b"#" * 2000)
    reply = operator.post("/api/missions", {"file": upload}, format="multipart")
    assert reply.status_code == 400 and "1024-byte limit" in reply.json()["errors"]["file"][0]
    assert Mission.objects.count() == 0


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"on_end": "explode"}, "on_end", "not one of hold, return, land"),
        ({"start_at": "2020-01-01T00:00:00Z"}, "start_at", "in the past"),
        ({"start_at": "tomorrow at noon"}, "start_at", "not an ISO-8601 time"),
        ({"start_at": "2999-01-01T00:00:00"}, "start_at", "no time zone"),
        ({"start_at": 1700000000}, "start_at", "must be an ISO-8601 time as a string"),
        ({"priority": 3}, "priority", "unknown field"),
        ({"source": 42}, "source", "must be a string"),
        ({"source": "  \n"}, "source", "empty"),
        ({"name": ""}, "name", "non-empty"),
    ],
)
def test_a_bad_field_is_refused_by_name_and_nothing_is_queued(
    operator: APIClient, ground: redis.Redis, body: dict[str, Any], field: str, words: str
) -> None:
    reply = launch(operator, **body)
    assert reply.status_code == 400, reply.json()
    assert reply.json()["code"] == "invalid"
    assert words in " ".join(reply.json()["errors"][field]), reply.json()
    assert Mission.objects.count() == 0 and queued(ground) == []


def test_a_body_that_is_not_an_object_is_refused(operator: APIClient, ground: redis.Redis) -> None:
    reply = operator.post("/api/missions", ["log(1)"], format="json")
    assert reply.status_code == 400 and reply.json()["code"] == "invalid"


def test_a_scheduled_mission_waits_until_its_time_then_the_scheduler_queues_it(
    operator: APIClient, ground: redis.Redis
) -> None:
    start = datetime.now(UTC) + timedelta(minutes=5)
    reply = launch(operator, start_at=start.isoformat())
    assert reply.status_code == 201, reply.json()
    mission_id = reply.json()["id"]
    assert reply.json()["startAtMs"] == int(start.timestamp() * 1000)
    assert queued(ground) == []
    assert dispatch.due() == [] and queued(ground) == []
    assert runner.claim(mission_id) is None, "a delivery before its time must not run it"
    assert dispatch.due(now=start + timedelta(seconds=1)) == [mission_id]
    assert queued(ground) == [mission_id]
    assert dispatch.due(now=start + timedelta(seconds=2)) == [], "handed over once"


def test_a_mission_handed_over_long_ago_and_never_claimed_is_handed_over_again(
    operator: APIClient, ground: redis.Redis, settings: Any
) -> None:
    mission_id = launch(operator).json()["id"]
    later = timezone.now() + timedelta(seconds=settings.FLEETDECK_MISSION_REQUEUE_S + 1)
    assert dispatch.due(now=later) == [mission_id]
    assert queued(ground) == [mission_id, mission_id]


def test_a_mission_is_claimed_once_however_often_its_task_is_delivered(
    operator: APIClient, ground: redis.Redis, fleet_redis: redis.Redis
) -> None:
    mission_id = launch(operator).json()["id"]
    first = runner.claim(mission_id)
    assert first is not None and first.status == "running" and first.worker
    assert fleet_redis.exists(keys.alive(mission_id))
    assert runner.claim(mission_id) is None
    assert runner.execute(mission_id) is None, "a second delivery runs nothing"


def test_viewers_read_but_cannot_launch_or_control(
    client_as: Callable[..., APIClient], ground: redis.Redis
) -> None:
    viewer = client_as("viewer")
    reply = launch(viewer)
    assert reply.status_code == 403 and "operator role" in reply.json()["detail"]
    assert Mission.objects.count() == 0 and queued(ground) == []
    mission_id = launch(client_as("operator")).json()["id"]
    assert viewer.get("/api/missions").status_code == 200
    assert viewer.get(f"/api/missions/{mission_id}").status_code == 200
    assert viewer.post("/api/missions/validate", {"source": SOURCE}, format="json").status_code == 200
    for method, path in [
        ("delete", f"/api/missions/{mission_id}"),
        ("post", f"/api/missions/{mission_id}/pause"),
        ("post", f"/api/missions/{mission_id}/resume"),
    ]:
        assert getattr(viewer, method)(path).status_code == 403, path
    assert Mission.objects.get(pk=mission_id).status == "pending"
    anonymous = client_as("anonymous")
    assert anonymous.get("/api/missions").status_code == 401
    assert client_as("nobody").get("/api/missions").status_code == 403


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("get", "/api/missions/m0000"),
        ("delete", "/api/missions/m0000"),
        ("post", "/api/missions/m0000/pause"),
        ("post", "/api/missions/m0000/resume"),
    ],
)
def test_an_unknown_mission_is_a_404_naming_it(
    operator: APIClient, ground: redis.Redis, method: str, path: str
) -> None:
    reply = getattr(operator, method)(path)
    assert reply.status_code == 404
    assert reply.json() == {"code": "mission_not_found", "detail": "no mission 'm0000'", "missionId": "m0000"}


def _ended(operator: APIClient) -> str:
    mission_id = launch(operator).json()["id"]
    Mission.objects.filter(pk=mission_id).update(status="finished", cause="success", ended_at=timezone.now())
    return mission_id


def test_an_ended_mission_cannot_be_paused_resumed_or_cancelled(
    operator: APIClient, ground: redis.Redis
) -> None:
    mission_id = _ended(operator)
    for method, path in [
        ("post", f"/api/missions/{mission_id}/pause"),
        ("post", f"/api/missions/{mission_id}/resume"),
        ("delete", f"/api/missions/{mission_id}"),
    ]:
        reply = getattr(operator, method)(path)
        assert reply.status_code == 409, path
        assert reply.json()["code"] == "mission_ended" and reply.json()["status"] == "finished"
    assert Mission.objects.get(pk=mission_id).status == "finished"


def test_a_pending_mission_cannot_be_paused(operator: APIClient, ground: redis.Redis) -> None:
    mission_id = launch(operator).json()["id"]
    reply = operator.post(f"/api/missions/{mission_id}/pause")
    assert reply.status_code == 409 and reply.json()["code"] == "mission_not_running"


def test_cancelling_a_pending_mission_ends_it_at_once_and_its_delivery_runs_nothing(
    operator: APIClient, ground: redis.Redis
) -> None:
    mission_id = launch(operator).json()["id"]
    reply = operator.delete(f"/api/missions/{mission_id}")
    assert reply.status_code == 200
    assert reply.json()["status"] == "cancelled" and reply.json()["cause"] == "user"
    assert reply.json()["causeMessage"] == "user request"
    assert runner.claim(mission_id) is None


def test_pause_resume_and_cancel_of_a_running_mission_reach_its_worker_through_redis(
    operator: APIClient, ground: redis.Redis, fleet_redis: redis.Redis, settings: Any
) -> None:
    settings.FLEETDECK_MISSION_CANCEL_WAIT_S = 0.2
    mission_id = launch(operator).json()["id"]
    assert runner.claim(mission_id) is not None

    def requests() -> list[str]:
        return [json.loads(r)["kind"] for r in fleet_redis.lrange(keys.control(mission_id), 0, -1)]

    reply = operator.post(f"/api/missions/{mission_id}/pause")
    assert reply.status_code == 200 and reply.json()["paused"] is True
    assert operator.post(f"/api/missions/{mission_id}/pause").status_code == 200  # already paused
    reply = operator.post(f"/api/missions/{mission_id}/resume")
    assert reply.status_code == 200 and reply.json()["paused"] is False
    reply = operator.delete(f"/api/missions/{mission_id}")
    assert reply.status_code == 202 and reply.json()["status"] == "running"  # no worker here to end it
    assert requests() == ["pause", "resume", "cancel"]
    kinds = [e["kind"] for e in operator.get(f"/api/missions/{mission_id}").json()["events"]]
    assert kinds == ["status", "pause", "resume", "cancel"]


def test_the_history_is_newest_first_filtered_and_paginated(
    client_as: Callable[..., APIClient], make_user: Callable[..., Any], ground: redis.Redis
) -> None:
    bob, alice = client_as("operator"), APIClient()
    alice.force_login(make_user("alice", Role.OPERATOR))
    ids = [launch(alice if i % 2 else bob, name=f"m{i}").json()["id"] for i in range(5)]
    MissionDrone.objects.create(mission_id=ids[1], drone_id="drone07")
    Mission.objects.filter(pk=ids[0]).update(status="failed", cause="script")

    def listed(**query: Any) -> list[str]:
        reply = bob.get("/api/missions", query)
        assert reply.status_code == 200, reply.json()
        return [m["id"] for m in reply.json()["results"]]

    assert listed() == ids[::-1]
    assert listed(author="alice") == [ids[3], ids[1]]
    assert listed(status="failed") == [ids[0]]
    assert listed(status=["failed", "pending"]) == ids[::-1]
    assert listed(drone="drone07") == [ids[1]]
    page = bob.get("/api/missions", {"page_size": 2, "page": 2}).json()
    assert page["count"] == 5 and [m["id"] for m in page["results"]] == [ids[2], ids[1]]
    assert page["next"] and page["previous"]
    reply = bob.get("/api/missions", {"stauts": "failed"})
    assert reply.status_code == 400 and "stauts" in reply.json()["errors"]
    assert bob.get("/api/missions", {"status": "lost"}).status_code == 400
    assert bob.get("/api/missions", {"page": 9}).status_code == 404


def test_a_mission_shows_its_log_trace_drones_and_their_tracks(
    operator: APIClient, ground: redis.Redis
) -> None:
    mission_id = launch(operator).json()["id"]
    Mission.objects.filter(pk=mission_id).update(
        status="failed", cause="script", detail="NameError: x", line=3
    )
    MissionDrone.objects.create(mission_id=mission_id, drone_id="drone01")
    MissionLogLine.objects.create(mission_id=mission_id, at_ms=1000, subroutine="main", text="hello")
    MissionTraceStep.objects.bulk_create(
        MissionTraceStep(mission_id=mission_id, at_ms=1000 + i, line=1 + i % 3, subroutine="main")
        for i in range(7)
    )
    at = timezone.now()
    for i in range(3):
        TelemetrySample.objects.create(
            drone_id="drone01",
            timestamp=at + timedelta(seconds=i),
            mission_id=mission_id,
            data={"position": {"lat": 40.0 + i / 1000, "lon": -8.0, "alt": 20.0}},
        )
    TelemetrySample.objects.create(
        drone_id="drone02", timestamp=at, mission_id=None, data={"position": {"lat": 1, "lon": 1, "alt": 1}}
    )
    body = operator.get(f"/api/missions/{mission_id}").json()
    assert body["failingLine"] == 3 and body["cause"] == "script" and body["detail"] == "NameError: x"
    assert body["causeMessage"] == "error in the mission script"
    assert body["logs"] == [{"atMs": 1000, "subroutine": "main", "text": "hello"}]
    assert body["traceTotal"] == 7 and [s["line"] for s in body["trace"]] == [1, 2, 3, 1, 2, 3, 1]
    assert body["usedDrones"] == ["drone01"]
    track = body["tracks"]["drone01"]
    assert [p[1] for p in track] == [40.0, 40.001, 40.002] and track[0][0] == int(at.timestamp() * 1000)
    assert set(body["tracks"]) == {"drone01"}


def test_validate_reports_problems_without_storing_anything(operator: APIClient, ground: redis.Redis) -> None:
    reply = operator.post("/api/missions/validate", {"source": SOURCE}, format="json")
    assert reply.json() == {"valid": True, "problems": []}
    reply = operator.post("/api/missions/validate", {"source": "if x\n"}, format="json")
    assert reply.status_code == 200 and reply.json()["valid"] is False
    assert reply.json()["problems"][0]["line"] == 1
    reply = operator.post("/api/missions/validate", {"source": SOURCE, "on_end": "x"}, format="json")
    assert reply.status_code == 400 and "on_end" in reply.json()["errors"]
    assert Mission.objects.count() == 0 and queued(ground) == []


def test_the_openapi_schema_describes_the_missions_endpoints(operator: APIClient) -> None:
    schema = operator.get("/api/schema", {"format": "json"}).json()
    paths = schema["paths"]
    assert set(paths["/api/missions"]) >= {"get", "post"}
    assert set(paths["/api/missions/{id}"]) >= {"get", "delete"}
    assert "post" in paths["/api/missions/{id}/pause"] and "post" in paths["/api/missions/validate"]
    body = paths["/api/missions"]["post"]["requestBody"]["content"]
    assert {"application/json", "multipart/form-data"} <= set(body)
