"""Parse and validate wire messages against :mod:`agent.protocol.schemas`.

Both sides call these functions, so a message the ground accepts is exactly a message the agent
accepts. Errors are :class:`ProtocolError` with field-level messages that name the offending key.
"""

from __future__ import annotations

import json
import math
import time
from functools import cache
from typing import Any

from jsonschema import Draft202012Validator

from agent.protocol import schemas


class ProtocolError(ValueError):
    """A message that does not follow the protocol; ``errors`` maps a field path to messages."""

    def __init__(self, errors: dict[str, list[str]]):
        self.errors = errors
        super().__init__("; ".join(f"{k}: {', '.join(v)}" for k, v in errors.items()))


def now_ms() -> int:
    """Wall-clock timestamp in milliseconds, as every message carries."""
    return time.time_ns() // 1_000_000


@cache
def _validator(kind: str, cmd: str | None = None, body_only: bool = False) -> Draft202012Validator:
    if kind == "command_envelope":
        schema = schemas.COMMAND_ENVELOPE_SCHEMA
    elif kind == "command":
        assert cmd is not None
        schema = schemas.command_body_schema(cmd) if body_only else schemas.command_schema(cmd)
    else:
        schema = schemas.MESSAGE_SCHEMAS[kind]
    return Draft202012Validator(schema)


def _field_errors(validator: Draft202012Validator, obj: Any) -> dict[str, list[str]]:
    errors: dict[str, list[str]] = {}
    for error in sorted(validator.iter_errors(obj), key=lambda e: list(e.absolute_path)):
        path = ".".join(str(p) for p in error.absolute_path)
        if error.validator == "required":
            # "'lat' is a required property" belongs to the missing field, not to the object.
            missing = error.message.split("'")[1]
            path = f"{path}.{missing}" if path else missing
            message = "this field is required"
        elif error.validator == "additionalProperties":
            unknown = ", ".join(sorted(set(error.instance) - set(error.schema["properties"])))
            path = f"{path}.{unknown}" if path else unknown
            message = "unknown parameter for this command"
        else:
            message = error.message
        errors.setdefault(path or "message", []).append(message)
    return errors


def _reject_non_finite(obj: Any, path: str = "") -> None:
    """JSON has no NaN/Infinity, but Python's parser accepts them: a NaN latitude must never fly."""
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ProtocolError({path or "message": ["must be a finite number"]})
    if isinstance(obj, dict):
        for key, value in obj.items():
            _reject_non_finite(value, f"{path}.{key}" if path else str(key))
    elif isinstance(obj, list):
        for i, value in enumerate(obj):
            _reject_non_finite(value, f"{path}.{i}" if path else str(i))


def loads(raw: str | bytes) -> dict[str, Any]:
    """Parse one message: bounded size, valid JSON, a JSON object, finite numbers only."""
    if len(raw) > schemas.MAX_MESSAGE_BYTES:
        raise ProtocolError(
            {"message": [f"{len(raw)} bytes exceeds the {schemas.MAX_MESSAGE_BYTES}-byte limit"]}
        )
    try:
        obj = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ProtocolError({"message": [f"invalid JSON: {exc}"]}) from None
    if not isinstance(obj, dict):
        raise ProtocolError({"message": ["must be a JSON object"]})
    _reject_non_finite(obj)
    return obj


def validate(kind: str, obj: Any) -> dict[str, Any]:
    """Check a telemetry, status, sensor or heartbeat message; returns it unchanged."""
    errors = _field_errors(_validator(kind), obj)
    if errors:
        raise ProtocolError(errors)
    return obj


def validate_command(obj: Any, *, body_only: bool = False) -> dict[str, Any]:
    """Check a command: first its envelope (so an unknown ``cmd`` gets one clear error), then the
    parameters of that command. ``body_only`` validates what an API client sends, which has no
    ``droneId`` nor ``timestamp`` yet."""
    if not isinstance(obj, dict):
        raise ProtocolError({"message": ["must be a JSON object"]})
    envelope = obj if not body_only else {"droneId": "x", "timestamp": 0, **obj}
    errors = _field_errors(_validator("command_envelope"), envelope)
    if errors:
        raise ProtocolError(errors)
    cmd, mode = obj["cmd"], obj["mode"]
    if schemas.COMMAND_MODES[cmd] != mode:
        raise ProtocolError({"mode": [f"'{cmd}' is a {schemas.COMMAND_MODES[cmd]} command, not {mode}"]})
    errors = _field_errors(_validator("command", cmd, body_only), obj)
    if errors:
        raise ProtocolError(errors)
    return obj


def decode(kind: str, raw: str | bytes) -> dict[str, Any]:
    """Parse and validate one message of ``kind`` ("command", "telemetry", "status", ...)."""
    obj = loads(raw)
    return validate_command(obj) if kind == "command" else validate(kind, obj)


def encode(obj: dict[str, Any]) -> str:
    """Serialise a message compactly; NaN is refused rather than sent."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)
