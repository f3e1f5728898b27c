"""The one-message-per-pipeline telemetry batch (fleet/bridge/batch.py)."""

from __future__ import annotations

import json

from fleet.bridge import batch


def test_a_batch_gives_back_every_message_in_order_with_its_drone() -> None:
    messages = [("drone01", '{"seq":1}'), ("drone02", '{"seq":2}'), ("drone01", '{"seq":3}')]
    assert list(batch.decode(batch.encode(messages))) == messages


def test_line_breaks_between_json_tokens_do_not_split_a_message() -> None:
    pretty = json.dumps({"droneId": "d1", "text": "a\nb", "n": [1, 2]}, indent=2)
    [(drone_id, raw)] = list(batch.decode(batch.encode([("d1", pretty)])))
    assert drone_id == "d1"
    assert json.loads(raw) == {"droneId": "d1", "text": "a\nb", "n": [1, 2]}


def test_an_empty_batch_has_no_messages() -> None:
    assert list(batch.decode(batch.encode([]))) == []
