"""The end stream's entries: what each event makes of them, and what a reader refuses."""

from __future__ import annotations

import pytest

from fleet.domain.events import MissionEndCause, MissionEndRequested, SensorLost
from fleet.domain.mission_end import EndRequest, MalformedEndRequest, from_event


def test_a_request_survives_its_stream_fields() -> None:
    request = from_event(MissionEndRequested("d1", 7, "m1", MissionEndCause.LINK_LOSS, "returned"))
    assert request is not None
    assert request.to_fields() == {
        "droneId": "d1", "missionId": "m1", "cause": "link_loss", "detail": "returned", "atMs": "7"
    }  # fmt: skip
    assert EndRequest.from_fields(request.to_fields()) == request


def test_a_lost_sensor_is_a_sensor_request_only_for_a_drone_in_a_mission() -> None:
    request = from_event(SensorLost("d1", 9, "temperature", "m1"))
    assert request == EndRequest(
        "d1", "m1", MissionEndCause.SENSOR, "temperature sensor lost", 9, "temperature"
    )
    assert request is not None and EndRequest.from_fields(request.to_fields()) == request
    assert from_event(SensorLost("d1", 9, "temperature", None)) is None


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"cause": "bored"}, "unknown cause 'bored'"),
        ({"atMs": "-3"}, "atMs must be milliseconds"),
        ({"droneId": ""}, "empty droneId"),
    ],
)
def test_a_bad_entry_is_refused_naming_what_is_wrong(change: dict[str, str], problem: str) -> None:
    fields = EndRequest("d1", "m1", MissionEndCause.MANUAL, "x", 1).to_fields()
    with pytest.raises(MalformedEndRequest, match=problem):
        EndRequest.from_fields({**fields, **change})
    with pytest.raises(MalformedEndRequest, match="missing detail"):
        EndRequest.from_fields({k: v for k, v in fields.items() if k != "detail"})
