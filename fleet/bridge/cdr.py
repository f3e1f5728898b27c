"""The text of a serialized ``std_msgs/String``, as the bridge's subscriptions receive it.

The bridge subscribes with ``raw=True``: rclpy then hands over the CDR bytes instead of building a
``String`` object per message, which costs ~7 us less CPU per message (31.7 -> 24.5 us in a bare
EventsExecutor subscriber at 5,000 msg/s on this machine; the bridge's CPU is what limits it at
1,000 drones). The layout is fixed by the DDS-XTypes CDR encoding: a 4-byte encapsulation header
(``00 01`` little-endian, ``00 00`` big-endian, then two option bytes), the string's length as a
uint32 counting its terminating NUL, the bytes, the NUL.

Decoding here is stricter than rclpy's (which replaces bytes that are not UTF-8 with U+FFFD and
lets such a message through): a payload that is not UTF-8 is dropped with its own reason, and a
payload over the size limit is dropped before it is decoded at all.
"""

from __future__ import annotations

from typing import Literal

from agent.protocol import schemas
from agent.protocol.signing import MAX_HEADER_BYTES
from fleet.bridge.intake import Dropped

_HEADER = 4
#: The envelope line (agent/protocol/signing.py) comes on top of a body of ``MAX_MESSAGE_BYTES``.
MAX_DATA_BYTES = schemas.MAX_MESSAGE_BYTES + MAX_HEADER_BYTES
_ORDER: dict[bytes, Literal["little", "big"]] = {b"\x00\x01": "little", b"\x00\x00": "big"}


def data_of(payload: bytes) -> bytes:
    """The bytes of the ``data`` of a CDR-serialized ``std_msgs/String``, or :class:`Dropped`."""
    order = _ORDER.get(payload[:2])
    if order is None or len(payload) < _HEADER + 4:
        raise Dropped("malformed_cdr", f"not a serialized std_msgs/String: {payload[:16]!r}")
    size = int.from_bytes(payload[_HEADER : _HEADER + 4], order)
    start = _HEADER + 4
    if size < 1 or start + size > len(payload) or payload[start + size - 1] != 0:
        raise Dropped("malformed_cdr", f"string length {size} does not fit a {len(payload)}-byte payload")
    if size - 1 > MAX_DATA_BYTES:
        raise Dropped("oversized", f"{size - 1} bytes exceeds the {MAX_DATA_BYTES}-byte limit")
    return payload[start : start + size - 1]


def text_of(data: bytes) -> str:
    """``data`` as text, or :class:`Dropped`: UTF-8 only, at most ``MAX_MESSAGE_BYTES``."""
    if len(data) > schemas.MAX_MESSAGE_BYTES:
        raise Dropped("oversized", f"{len(data)} bytes exceeds the {schemas.MAX_MESSAGE_BYTES}-byte limit")
    try:
        return data.decode()
    except UnicodeDecodeError as exc:
        raise Dropped("encoding", f"not UTF-8: {exc}") from None


def string_of(payload: bytes) -> str:
    """The ``data`` of a CDR-serialized ``std_msgs/String`` as text, or :class:`Dropped`."""
    return text_of(data_of(payload))
