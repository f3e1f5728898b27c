"""The codec's rules beyond JSON Schema: text, numbers, nesting and keys that some reader would
misread or choke on are refused with an error naming the field, on every path a message takes."""

from __future__ import annotations

import json

import pytest

from agent.protocol import (
    ProtocolError,
    check_values,
    decode,
    encode,
    loads,
    parse,
    validate,
    validate_command,
)
from agent.protocol.schemas import MAX_NESTING_DEPTH

ARM = {"droneId": "drone01", "timestamp": 1, "mode": "action", "cmd": "arm"}


def _nested(levels: int) -> str:
    return "[" * levels + "]" * levels


@pytest.mark.parametrize(
    ("raw", "code", "field"),
    [
        (r'{"cmdId": "\ud800"}', "invalid_text", "cmdId"),
        (r'{"a": {"b": ["ok", "x\udfff"]}}', "invalid_text", "a.b.1"),
        (r'{"\ud800": 1}', "invalid_text", "message"),
        (b'{"a": "\xed\xa0\x80"}', "encoding", "message"),
        (b'{"a": "\xff"}', "encoding", "message"),
        ('{"cmd": "land", "cmd": "arm"}', "duplicate_key", "cmd"),
        ('{"a": {"lat": 1, "lat": 2}}', "duplicate_key", "lat"),
        ('{"a": NaN}', "non_finite", "a"),
        ('{"a": [1, -Infinity]}', "non_finite", "a.1"),
        ('{"a": 1e999}', "non_finite", "a"),
        (_nested(995), "too_deep", "message"),
        ('{"a": ' + _nested(MAX_NESTING_DEPTH) + "}", "too_deep", "a"),
        ("[1]", "not_object", "message"),
        ('{"a": ', "invalid_json", "message"),
        ('{"a": "' + "x" * 70_000 + '"}', "oversized", "message"),
    ],
)
def test_loads_refuses_what_a_reader_could_misread_naming_the_field(
    raw: str | bytes, code: str, field: str
) -> None:
    with pytest.raises(ProtocolError) as caught:
        loads(raw)
    assert caught.value.code == code
    assert field in caught.value.errors, caught.value.errors


def test_loads_accepts_surrogate_pairs_and_nesting_up_to_the_limit() -> None:
    raw = r'{"emoji": "\ud83d\ude81", "deep": ' + _nested(MAX_NESTING_DEPTH - 1) + "}"
    obj = loads(raw)
    assert obj["emoji"] == "\U0001f681"
    assert loads(raw.encode()) == obj


def test_parse_takes_any_json_value_with_its_own_size_limit() -> None:
    assert parse("[1, 2]") == [1, 2]
    with pytest.raises(ProtocolError) as caught:
        parse("[1, 2]", max_bytes=3)
    assert caught.value.code == "oversized"
    with pytest.raises(ProtocolError) as caught:
        parse('[{"k": 1, "k": 1}]')
    assert caught.value.code == "duplicate_key"


def test_a_command_built_in_python_with_a_lone_surrogate_is_refused() -> None:
    """Mission code hands the fleet client dicts, not JSON: the same rule holds for them."""
    with pytest.raises(ProtocolError) as caught:
        validate_command({"mode": "action", "cmd": "arm", "cmdId": "m-\ud800"}, body_only=True)
    assert "cmdId" in caught.value.errors and "surrogate" in str(caught.value)
    with pytest.raises(ProtocolError):
        validate_command({**ARM, "cmdId": "\udc00"})


def test_validate_and_encode_refuse_what_loads_refuses() -> None:
    status = {"droneId": "drone01", "timestamp": 1, "command": "arm", "state": "failure", "reason": "\ud800"}
    with pytest.raises(ProtocolError) as caught:
        validate("status", status)
    assert "reason" in caught.value.errors
    with pytest.raises(ProtocolError):
        encode(status)
    with pytest.raises(ProtocolError):
        encode({**ARM, "value": json.loads(_nested(MAX_NESTING_DEPTH + 5))})
    assert json.loads(encode({**ARM, "cmdId": "\U0001f681"}))["cmdId"] == "\U0001f681"


def test_check_values_does_not_recurse_on_a_deep_value() -> None:
    value: list = []
    for _ in range(100_000):  # far deeper than the interpreter's recursion limit
        value = [value]
    with pytest.raises(ProtocolError) as caught:
        check_values({"x": value})
    assert caught.value.code == "too_deep"


def test_decode_of_a_command_applies_the_rules_first() -> None:
    raw = json.dumps(ARM)[:-1] + ', "cmd": "land"}'
    with pytest.raises(ProtocolError) as caught:
        decode("command", raw)
    assert caught.value.code == "duplicate_key"
    assert decode("command", json.dumps(ARM)) == ARM
