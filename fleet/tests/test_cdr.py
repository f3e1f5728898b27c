"""Reading serialized ``std_msgs/String`` payloads: what rclpy itself produces, and every way a
foreign publisher's bytes can be wrong."""

from __future__ import annotations

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from agent.protocol import schemas
from fleet.bridge.cdr import string_of
from fleet.bridge.intake import Dropped


@pytest.mark.parametrize("text", ["", '{"droneId":"d1"}', "héllo ✈", "x" * schemas.MAX_MESSAGE_BYTES])
def test_it_reads_what_rclpy_serializes(text: str) -> None:
    assert string_of(serialize_message(String(data=text))) == text


def test_it_reads_big_endian_payloads() -> None:
    body = b'{"a":1}'
    assert string_of(b"\x00\x00\x00\x00" + (len(body) + 1).to_bytes(4, "big") + body + b"\x00") == '{"a":1}'


def cdr(body: bytes, size: int | None = None) -> bytes:
    length = len(body) + 1 if size is None else size
    return b"\x00\x01\x00\x00" + length.to_bytes(4, "little") + body + b"\x00"


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "malformed_cdr"),
        (b"\x00\x01\x00", "malformed_cdr"),
        (b"\x07\x07\x00\x00" + b"\x02\x00\x00\x00a\x00", "malformed_cdr"),  # unknown encapsulation
        (cdr(b"abc", size=0), "malformed_cdr"),
        (cdr(b"abc", size=40), "malformed_cdr"),  # longer than the payload
        (cdr(b"abc")[:-1] + b"x", "malformed_cdr"),  # no terminating NUL
        (cdr(b'{"\xff"}'), "encoding"),
        (cdr(b"x" * (schemas.MAX_MESSAGE_BYTES + 1)), "oversized"),
    ],
)
def test_it_names_what_is_wrong_with_a_payload(payload: bytes, reason: str) -> None:
    with pytest.raises(Dropped) as caught:
        string_of(payload)
    assert caught.value.reason == reason
    assert caught.value.detail
