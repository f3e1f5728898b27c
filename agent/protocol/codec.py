"""Parse and validate wire messages against :mod:`agent.protocol.schemas`.

Both sides call these functions, so a message the ground accepts is exactly a message the agent
accepts. Errors are :class:`ProtocolError` with field-level messages that name the offending key.
"""

from __future__ import annotations

import json
import math
import re
import time
from functools import cache
from typing import Any

from jsonschema import Draft202012Validator

from agent.protocol import schemas


class ProtocolError(ValueError):
    """A message that does not follow the protocol; ``errors`` maps a field path to messages and
    ``code`` says which rule it broke (the bridge counts dropped messages by it): ``oversized``,
    ``encoding``, ``invalid_json``, ``duplicate_key``, ``too_deep``, ``invalid_text``,
    ``non_finite``, ``not_object``, or ``schema``."""

    def __init__(self, errors: dict[str, list[str]], code: str = "schema"):
        self.errors = errors
        self.code = code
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


#: A UTF-16 surrogate code point: JSON's ``\ud800`` escape yields one alone, which is not a Unicode
#: character, cannot be encoded as UTF-8 and fails whatever stores or forwards the string later.
_SURROGATE = re.compile("[\ud800-\udfff]")


def _text_problem(text: str) -> str | None:
    match = _SURROGATE.search(text)
    if match is None:
        return None
    return (
        f"holds the lone surrogate {ascii(match.group())[1:-1]} at character {match.start()}, "
        "which is not a Unicode character (strings must be valid Unicode text)"
    )


def check_values(obj: Any) -> None:
    """Refuse what JSON Schema does not see: strings (keys included) that are not valid Unicode
    text, numbers that are not finite (Python's parser accepts NaN; a NaN latitude must never
    fly), and nesting deeper than ``MAX_NESTING_DEPTH``. Walks with its own stack, so a deeply
    nested value is refused rather than exhausting the interpreter's."""
    stack: list[tuple[Any, str, int]] = [(obj, "", 1)]
    while stack:
        value, path, depth = stack.pop()
        if isinstance(value, str):
            if (problem := _text_problem(value)) is not None:
                raise ProtocolError({path or "message": [problem]}, "invalid_text")
        elif isinstance(value, float):
            if not math.isfinite(value):
                raise ProtocolError({path or "message": ["must be a finite number"]}, "non_finite")
        elif isinstance(value, (dict, list)):
            if depth > schemas.MAX_NESTING_DEPTH:
                raise _too_deep(path.split(".", 1)[0])  # the field, not a path of 32 indexes
            if isinstance(value, dict):
                for key, item in value.items():
                    name = str(key)
                    if (problem := _text_problem(name)) is not None:
                        raise ProtocolError({path or "message": [f"a key {problem}"]}, "invalid_text")
                    stack.append((item, f"{path}.{name}" if path else name, depth + 1))
            else:
                stack.extend(
                    (item, f"{path}.{i}" if path else str(i), depth + 1) for i, item in enumerate(value)
                )


def _too_deep(path: str = "") -> ProtocolError:
    return ProtocolError(
        {path or "message": [f"nested more than {schemas.MAX_NESTING_DEPTH} levels deep"]}, "too_deep"
    )


def unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook``: an object naming a key twice is refused, not read as its last value
    (``{"cmd": "land", "cmd": "arm"}`` must not arm a drone some readers would land)."""
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise ProtocolError({key: ["this key is given more than once"]}, "duplicate_key")
            seen.add(key)
    return obj


def parse(raw: str | bytes, max_bytes: int = schemas.MAX_MESSAGE_BYTES) -> Any:
    """Parse JSON from outside: at most ``max_bytes``, UTF-8, no key given twice, then the rules
    of :func:`check_values`. Any JSON value; :func:`loads` also requires an object."""
    if len(raw) > max_bytes:
        raise ProtocolError(
            {"message": [f"{len(raw)} bytes exceeds the {max_bytes}-byte limit"]}, "oversized"
        )
    if isinstance(raw, (bytes, bytearray)):
        # json.loads would decode bytes with "surrogatepass", letting encoded surrogates through.
        try:
            raw = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProtocolError({"message": [f"not UTF-8: {exc}"]}, "encoding") from None
    try:
        obj = json.loads(raw, object_pairs_hook=unique_keys)
    except ProtocolError:
        raise
    except RecursionError:  # deeper than the parser's own stack allows: far beyond the limit
        raise _too_deep() from None
    except ValueError as exc:
        raise ProtocolError({"message": [f"invalid JSON: {exc}"]}, "invalid_json") from None
    check_values(obj)
    return obj


def loads(raw: str | bytes) -> dict[str, Any]:
    """Parse one message: the rules of :func:`parse`, and a JSON object."""
    obj = parse(raw)
    if not isinstance(obj, dict):
        raise ProtocolError({"message": ["must be a JSON object"]}, "not_object")
    return obj


def validate(kind: str, obj: Any) -> dict[str, Any]:
    """Check a telemetry, status, sensor or heartbeat message; returns it unchanged."""
    check_values(obj)
    errors = _field_errors(_validator(kind), obj)
    if errors:
        raise ProtocolError(errors)
    return obj


def validate_command(obj: Any, *, body_only: bool = False) -> dict[str, Any]:
    """Check a command: first its envelope (so an unknown ``cmd`` gets one clear error), then the
    parameters of that command. ``body_only`` validates what an API client sends, which has no
    ``droneId`` nor ``timestamp`` yet."""
    if not isinstance(obj, dict):
        raise ProtocolError({"message": ["must be a JSON object"]}, "not_object")
    check_values(obj)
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
    """Serialise a message compactly; what :func:`check_values` refuses is refused, not sent."""
    check_values(obj)
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)
