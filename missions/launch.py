"""What a launch request must be, checked before anything is stored or queued.

One function, :func:`check_launch`, for both shapes the API accepts — a JSON body
``{"source", "name", "on_end", "start_at"}`` and a ``.py`` file upload with the same fields beside
it — so that every rule is in one place: known fields only, UTF-8 source within
``FLEETDECK_MISSION_MAX_SOURCE_BYTES``, ``on_end`` one of the engine's actions, ``start_at`` an
ISO-8601 time with a time zone that is not in the past, and a source that compiles under the
sandbox's policy (else :class:`~missions.errors.InvalidSource` with each problem's line and column).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import PurePath
from typing import Any

from django.conf import settings
from django.utils import timezone

from missions.engine.api import ON_END_CHOICES, validate_source
from missions.errors import InvalidMission, InvalidSource

FIELDS = ("source", "name", "on_end", "start_at")
#: The upload's own field, in place of ``source``.
FILE_FIELD = "file"
NAME_MAX = 200
DEFAULT_NAME = "mission"


@dataclass(frozen=True)
class Launch:
    source: str
    name: str
    on_end: str
    start_at: datetime | None


def check_launch(data: Mapping[str, Any], upload: tuple[str, bytes] | None = None) -> Launch:
    """The launch ``data`` asks for (``upload``: the file's name and bytes, in place of ``source``);
    raises :class:`InvalidMission` naming every bad field, then :class:`InvalidSource`."""
    errors: dict[str, list[str]] = {}
    allowed = (*FIELDS[1:], FILE_FIELD) if upload is not None else FIELDS
    for key in sorted(set(data) - set(allowed)):
        errors[key] = [f"unknown field; expected {', '.join(allowed)}"]
    source = _source(data.get("source"), upload, errors)
    name = _name(data.get("name"), upload, errors)
    on_end = data.get("on_end", "hold")
    if on_end not in ON_END_CHOICES:
        errors["on_end"] = [f"{on_end!r} is not one of {', '.join(ON_END_CHOICES)}"]
    start_at = _start_at(data.get("start_at"), errors)
    if errors:
        raise InvalidMission(errors)
    assert source is not None
    problems = validate_source(source)
    if problems:
        raise InvalidSource(
            [{"line": p.line, "column": p.column, "message": p.message, "kind": p.kind} for p in problems]
        )
    return Launch(source, name, on_end, start_at)


def _source(value: Any, upload: tuple[str, bytes] | None, errors: dict[str, list[str]]) -> str | None:
    field = "source" if upload is None else FILE_FIELD
    limit = settings.FLEETDECK_MISSION_MAX_SOURCE_BYTES
    if upload is not None:
        raw = upload[1]
        if len(raw) > limit:
            errors[field] = [f"{len(raw)} bytes, more than the {limit}-byte limit"]
            return None
        try:
            value = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            errors[field] = [f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start}"]
            return None
    elif value is None:
        errors[field] = ["this field is required (or upload a .py file as multipart field 'file')"]
        return None
    elif not isinstance(value, str):
        errors[field] = [f"must be a string, not {type(value).__name__}"]
        return None
    elif len(value.encode("utf-8", "surrogatepass")) > limit:
        errors[field] = [f"more than the {limit}-byte limit"]
        return None
    if not value.strip():
        errors[field] = ["the mission is empty"]
        return None
    if "\x00" in value:
        errors[field] = ["contains a NUL character"]
        return None
    return value


def _name(value: Any, upload: tuple[str, bytes] | None, errors: dict[str, list[str]]) -> str:
    if value is None:
        stem = PurePath(upload[0]).stem if upload is not None else ""
        return stem[:NAME_MAX] or DEFAULT_NAME
    if not isinstance(value, str) or not value.strip():
        errors["name"] = ["must be a non-empty string"]
        return DEFAULT_NAME
    if len(value) > NAME_MAX:
        errors["name"] = [f"longer than {NAME_MAX} characters"]
    return value.strip()


def _start_at(value: Any, errors: dict[str, list[str]]) -> datetime | None:
    if value is None:
        return None
    if not isinstance(value, str):
        errors["start_at"] = [f"must be an ISO-8601 time as a string, not {type(value).__name__}"]
        return None
    try:
        when = datetime.fromisoformat(value)
    except ValueError:
        errors["start_at"] = [f"{value!r} is not an ISO-8601 time (e.g. 2027-03-01T14:30:00Z)"]
        return None
    if when.tzinfo is None:
        errors["start_at"] = [f"{value!r} has no time zone: add Z or an offset such as +01:00"]
        return None
    now = timezone.now()
    if when < now:
        errors["start_at"] = [f"{value!r} is in the past (the ground's clock says {now.isoformat()})"]
        return None
    return when
