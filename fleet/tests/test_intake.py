"""The telemetry fast path accepts exactly what the shared schema accepts."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from agent.protocol import ProtocolError, validate
from fleet.bridge import intake
from fleet.tests import messages

VALID = messages.telemetry("drone01")


def _mutations() -> list[tuple[str, Any, bool]]:
    """(path, value) pairs, each breaking or stretching one field; None path value means delete."""
    delete = object()
    cases: list[tuple[str, Any]] = []
    for key in VALID:
        cases.append((key, delete))
        values: tuple[Any, ...] = (None, True, 1, -1, 1.5, "x", [], {}, 10**20, 2.0)
        for value in values:
            cases.append((key, value))
    nested = {
        "battery.remaining_percent": (None, 0, 1, 1.01, -0.1, True, "0.5", delete),
        "battery.voltage": (None, 0, -1, 12.0, False, delete),
        "gpsInfo.fixType": ("fix_3d", "bad", None, 3, delete),
        "gpsInfo.satellites": (0, -1, 3.0, 3.5, True, None, delete),
        "home.lat": (90, 90.0001, -90, "1", delete),
        "home.lon": (180, -180.5, None, delete),
        "home.alt": (-1000, "x", None, delete),
        "position.lat": (91, 0, delete),
        "position.relative_alt": (0, -3.5, "x", None, True, delete),
        "position.alt": (1e6, True, delete),
        "healthFail": (["gyrometer"], ["gyro"], [1], "gyrometer", [None]),
        "droneId": ("a" * 64, "a" * 65, "", "bad id", "ok.id-1_x", "drone\n"),
        "timestamp": (0, -1, 1.0, 1.5, True, "1"),
        "home": (None, {"lat": 1, "lon": 2, "alt": 3}, {"lat": 1, "lon": 2}, []),
        "speed": (0, -0.1, 1e3),
        "armed": (0, 1, False),
        "flight_mode": ("land", "LAND", "takeoff"),
        "landed_state": ("in_air", "flying"),
    }
    for path, values in nested.items():
        cases.extend((path, v) for v in values)
    return [(p, (None if v is delete else v), v is delete) for p, v in cases]


def _mutate(path: str, value: Any, delete: bool) -> dict[str, Any]:
    msg = copy.deepcopy(VALID)
    *parents, leaf = path.split(".")
    target: Any = msg
    for part in parents:
        target = target[part]
    if not isinstance(target, dict):
        return msg
    if delete:
        target.pop(leaf, None)
    else:
        target[leaf] = value
    return msg


def _schema_accepts(msg: dict[str, Any]) -> bool:
    try:
        validate("telemetry", msg)
    except ProtocolError:
        return False
    return True


@pytest.mark.parametrize(("path", "value", "delete"), _mutations())
def test_the_fast_path_agrees_with_the_schema(path: str, value: Any, delete: bool) -> None:
    msg = _mutate(path, value, delete)
    assert (intake.telemetry_problem(msg) is None) == _schema_accepts(msg), (path, value, delete)


def test_the_fast_path_accepts_extra_fields_as_the_schema_does() -> None:
    msg = {**VALID, "sentNs": 123, "extra": {"any": [1, 2]}}
    assert intake.telemetry_problem(msg) is None
    assert _schema_accepts(msg)


def test_decode_names_the_reason_of_every_drop() -> None:
    cases = {
        "oversized": json.dumps({**VALID, "junk": "x" * 70_000}),
        "invalid_json": '{"droneId": ',
        "not_object": '"text"',
        "non_finite": json.dumps(VALID).replace("-0.29", "1e999"),
        "no_drone_id": json.dumps({**VALID, "droneId": 5}),
        "schema": json.dumps({**VALID, "speed": -1}),
        "duplicate_key": json.dumps(VALID)[:-1] + ', "armed": true}',
        "invalid_text": json.dumps({**VALID, "note": "\ud800"}),
        "too_deep": json.dumps({**VALID, "extra": json.loads("[" * 40 + "]" * 40)}),
    }
    for reason, raw in cases.items():
        with pytest.raises(intake.Dropped) as caught:
            intake.decode("telemetry", raw)
        assert caught.value.reason == reason, raw[:80]
    with pytest.raises(intake.Dropped) as caught:  # overflow needs no exponent
        intake.decode("telemetry", json.dumps(VALID).replace("-0.29", "1" * 400 + ".5"))
    assert caught.value.reason == "non_finite"
    with pytest.raises(intake.Dropped, match="Infinity"):
        intake.decode("status", '{"droneId": "d", "timestamp": 1, "state": "x", "altitude": -Infinity}')


def test_a_status_with_a_lone_surrogate_is_dropped_naming_the_field() -> None:
    status = messages.status("drone01", command="takeoff", state="failure", cmdId="c1", reason="\udc00")
    with pytest.raises(intake.Dropped) as caught:
        intake.decode("status", json.dumps(status))
    assert caught.value.reason == "invalid_text" and "reason" in caught.value.detail
    assert caught.value.drone_id == "drone01"


def test_surrogate_pairs_and_nesting_up_to_the_limit_pass() -> None:
    nested = json.loads("[" * 31 + "]" * 31)  # levels 2 to 32: the message itself is level 1
    msg = {**VALID, "note": "\U0001f681", "extra": nested}
    assert intake.decode("telemetry", json.dumps(msg)) == msg


def test_decode_keeps_full_validation_for_statuses() -> None:
    status = messages.status("drone01", command="takeoff", state="start", cmdId="c1")
    assert intake.decode("status", json.dumps(status)) == status
    with pytest.raises(intake.Dropped) as caught:
        intake.decode("status", json.dumps({**status, "state": "flying"}))
    assert caught.value.reason == "schema" and "state" in caught.value.detail
