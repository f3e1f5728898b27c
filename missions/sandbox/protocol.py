"""The pipe between a mission's sandbox process and its supervisor: framing and the message set.

A frame is a 4-byte big-endian length and that many bytes of UTF-8 JSON, one object with a ``t``
(type) key. The child's requests (``call``) carry an ``id`` chosen by the child and unique in the
run, so several subroutines can wait on the fleet at once and each ``reply`` finds its caller; every
request names a drone only by the *handle* the supervisor gave it at assignment, never by an id the
child could make up. The child has nothing but this pipe: no socket, no file, no environment.

Messages from the child (:data:`CHILD_MESSAGES`):

- ``ready`` — the code compiled and runs;
- ``call`` ``{id, op, args, sub, line}`` — a request (:data:`OPS`) from subroutine ``sub`` at ``line``;
- ``cancel`` ``{id}`` — the subroutine waiting on request ``id`` was stopped;
- ``log`` ``{text, sub, at}``, ``trace`` ``{steps: [[at, line, sub], …], coalesced}``;
- ``fail`` ``{cause, detail, line, sub}`` — the mission fails (the first one counts);
- ``done`` — every subroutine ended.

Messages to the child (:data:`SUPERVISOR_MESSAGES`): ``init`` ``{source, limits}`` (first and once),
``reply`` ``{id, ok, value}`` or ``{id, ok: false, cause, detail}``, ``stop`` ``{reason}``.
"""

from __future__ import annotations

import json
import struct
from typing import IO, Any

#: Requests the child may make, with the argument names each takes.
OPS: dict[str, frozenset[str]] = {
    "assign": frozenset({"requirements"}),
    "revoke": frozenset({"handle"}),
    "replace": frozenset({"handle"}),
    "command": frozenset({"handle", "body", "until"}),
    "drone": frozenset({"handle"}),
    "telemetry": frozenset({"handle"}),
    "enable": frozenset({"name", "params"}),
    "disable": frozenset({"name"}),
}
CHILD_MESSAGES = frozenset({"ready", "call", "cancel", "log", "trace", "fail", "done"})
SUPERVISOR_MESSAGES = frozenset({"init", "reply", "stop"})

_HEADER = struct.Struct(">I")
#: Largest frame the supervisor accepts from the child: a longer one is a protocol violation.
MAX_CHILD_FRAME = 256 * 1024
#: Largest frame the child accepts (the init frame carries the whole source).
MAX_SUPERVISOR_FRAME = 8 * 1024 * 1024


class ProtocolViolation(Exception):
    """The peer sent something that is not a frame of this protocol."""


def encode(message: dict[str, Any]) -> bytes:
    payload = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
    return _HEADER.pack(len(payload)) + payload


def write_frame(stream: IO[bytes], message: dict[str, Any]) -> None:
    """Write one frame and flush (callers hold their own lock when threads share ``stream``)."""
    stream.write(encode(message))
    stream.flush()


def _read_exactly(stream: IO[bytes], size: int) -> bytes | None:
    chunks, left = [], size
    while left:
        chunk = stream.read(left)
        if not chunk:
            if left == size:
                return None
            raise ProtocolViolation(f"the pipe closed in the middle of a frame ({size - left}/{size} bytes)")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def read_frame(stream: IO[bytes], max_size: int, allowed: frozenset[str]) -> dict[str, Any] | None:
    """The next message, or None at end of stream; :class:`ProtocolViolation` for anything that is
    not a JSON object of an ``allowed`` type within ``max_size`` bytes."""
    header = _read_exactly(stream, _HEADER.size)
    if header is None:
        return None
    (size,) = _HEADER.unpack(header)
    if size > max_size:
        raise ProtocolViolation(f"a frame of {size} bytes exceeds the {max_size}-byte limit")
    payload = _read_exactly(stream, size)
    if payload is None:
        raise ProtocolViolation("the pipe closed after a frame header")
    try:
        message = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ProtocolViolation(f"a frame is not JSON: {exc}") from None
    if not isinstance(message, dict) or message.get("t") not in allowed:
        raise ProtocolViolation(f"unexpected message {str(message)[:200]}")
    return message
