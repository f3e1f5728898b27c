"""Decoding of raw ROS 2 payloads into validated messages, with a fast path for telemetry.

Full validation with ``agent.protocol`` (jsonschema) costs about 130 us per telemetry message on
this machine: two thirds of a core at the 5,000 msg/s target. Telemetry is therefore checked by
:func:`telemetry_problem`, a hand-written check of exactly the rules of
``schemas.TELEMETRY_SCHEMA`` (about 9 us; ``bench/bench_intake.py`` prints both). It only ever
*accepts* on its own: a message it refuses is handed to the full validator, whose field-level
errors are what gets logged, so the schema stays the single truth for what is wrong (and a fast
path stricter than the schema would still let a valid message through). Status and sensor
messages (a few per second) always get full validation. ``fleet/tests/test_intake.py`` checks
that both agree on a corpus of broken messages.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, TypeGuard

from agent.protocol import codec, schemas

KINDS = ("telemetry", "status", "sensor")

# jsonschema applies "pattern" with re.search: mirror it exactly, quirks included.
_DRONE_ID = re.compile(schemas.DRONE_ID_PATTERN)
_FLIGHT_MODES = frozenset(schemas.FLIGHT_MODES)
_FIX_TYPES = frozenset(schemas.FIX_TYPES)
_HEALTH = frozenset(schemas.HEALTH_FAILURES)
_LANDED = frozenset(schemas.LANDED_STATES)


class Dropped(Exception):
    """A message the bridge drops; ``reason`` is the counter name, ``detail`` goes to the log."""

    def __init__(self, reason: str, detail: str, drone_id: str | None = None):
        self.reason = reason
        self.detail = detail
        self.drone_id = drone_id
        super().__init__(f"{reason}: {detail}")


class _NonFinite(ValueError):
    pass


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e999 parses as inf
        raise _NonFinite(text)
    return value


def _reject_constant(text: str) -> Any:
    raise _NonFinite(text)  # NaN, Infinity, -Infinity


#: Built once: ``json.loads`` with any hook builds a new decoder (and its C scanner) per call,
#: which cost ~7 us of the ~20 us a telemetry message's parse took.
_DECODER = json.JSONDecoder(
    parse_float=_finite_float, parse_constant=_reject_constant, object_pairs_hook=codec.unique_keys
)


def parse(raw: str) -> dict[str, Any]:
    """Size, JSON, object, no key given twice, finite numbers, valid text, bounded nesting: the
    rules of ``codec.loads``, refusing non-finite numbers inside the parser instead of walking the
    result again."""
    if len(raw) > schemas.MAX_MESSAGE_BYTES:
        raise Dropped("oversized", f"{len(raw)} bytes exceeds the {schemas.MAX_MESSAGE_BYTES}-byte limit")
    try:
        obj = _DECODER.decode(raw)
    except _NonFinite as exc:
        raise Dropped("non_finite", f"non-finite number {exc}") from None
    except codec.ProtocolError as exc:
        raise Dropped(exc.code, str(exc)) from None
    except RecursionError:
        raise Dropped("too_deep", f"nested more than {schemas.MAX_NESTING_DEPTH} levels deep") from None
    except ValueError as exc:
        raise Dropped("invalid_json", f"invalid JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise Dropped("not_object", f"must be a JSON object, not {type(obj).__name__}")
    # The text is UTF-8 (cdr.string_of), so a lone surrogate can only come from a \u escape, and
    # deep nesting needs as many brackets: the walk runs only when either could be there.
    if "\\u" in raw or raw.count("{") + raw.count("[") > schemas.MAX_NESTING_DEPTH:
        try:
            codec.check_values(obj)
        except codec.ProtocolError as exc:
            raise Dropped(exc.code, str(exc), _drone_id_of(obj)) from None
    return obj


def _num(value: Any) -> TypeGuard[int | float]:
    return type(value) is int or type(value) is float  # bool is not a number in JSON Schema


def _int(value: Any) -> TypeGuard[int | float]:
    return type(value) is int or (type(value) is float and value.is_integer())


def _in_range(value: Any, low: float, high: float) -> bool:
    return _num(value) and low <= value <= high


def _position_problem(pos: Any, where: str) -> str | None:
    if type(pos) is not dict:
        return f"{where} must be an object"
    if not _in_range(pos.get("lat"), -90, 90) or not _in_range(pos.get("lon"), -180, 180):
        return f"{where}.lat/lon"
    if not _num(pos.get("alt")):
        return f"{where}.alt"
    return None


def telemetry_problem(msg: dict[str, Any]) -> str | None:
    """``None`` when ``msg`` satisfies ``TELEMETRY_SCHEMA``, else the first field found wrong."""
    drone_id = msg.get("droneId")
    if type(drone_id) is not str or not _DRONE_ID.search(drone_id):
        return "droneId"
    ts = msg.get("timestamp")
    if not _int(ts) or ts < 0:
        return "timestamp"
    if type(msg.get("armed")) is not bool:
        return "armed"
    battery = msg.get("battery")
    if type(battery) is not dict or "remaining_percent" not in battery or "voltage" not in battery:
        return "battery"
    remaining, voltage = battery["remaining_percent"], battery["voltage"]
    if remaining is not None and not _in_range(remaining, 0, 1):
        return "battery.remaining_percent"
    if voltage is not None and not (_num(voltage) and voltage >= 0):
        return "battery.voltage"
    mode = msg.get("flight_mode")
    if type(mode) is not str or mode not in _FLIGHT_MODES:
        return "flight_mode"
    gps = msg.get("gpsInfo")
    if type(gps) is not dict:
        return "gpsInfo"
    fix, sats = gps.get("fixType"), gps.get("satellites")
    if type(fix) is not str or fix not in _FIX_TYPES or not _int(sats) or sats < 0:
        return "gpsInfo"
    if not _num(msg.get("heading")):
        return "heading"
    health = msg.get("healthFail")
    if type(health) is not list or any(type(h) is not str or h not in _HEALTH for h in health):
        return "healthFail"
    if "home" not in msg:
        return "home"
    home = msg["home"]
    if home is not None and (problem := _position_problem(home, "home")):
        return problem
    landed = msg.get("landed_state")
    if type(landed) is not str or landed not in _LANDED:
        return "landed_state"
    position = msg.get("position")
    if problem := _position_problem(position, "position"):
        return problem
    assert position is not None  # _position_problem refused anything but an object
    if "relative_alt" in position and not _num(position["relative_alt"]):
        return "position.relative_alt"
    speed = msg.get("speed")
    if not (_num(speed) and speed >= 0):
        return "speed"
    return None


def _drone_id_of(obj: dict[str, Any]) -> str | None:
    drone_id = obj.get("droneId")
    return drone_id if type(drone_id) is str and _DRONE_ID.search(drone_id) else None


def decode(kind: str, raw: str) -> dict[str, Any]:
    """A validated message of ``kind`` ("telemetry", "status", "sensor"), or :class:`Dropped`."""
    obj = parse(raw)
    if kind == "telemetry" and telemetry_problem(obj) is None:
        return obj
    try:
        return codec.validate(kind, obj)
    except codec.ProtocolError as exc:
        drone_id = _drone_id_of(obj)
        reason = "no_drone_id" if drone_id is None else "schema"
        raise Dropped(reason, str(exc), drone_id) from None
