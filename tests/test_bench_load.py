"""The load generator's hand-made serialization is the one rclpy makes, and the bridge reads it:
a mistake here would show in a benchmark as malformed messages, not as a faster ground station."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from fleet.bridge import cdr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from load_telemetry import cdr_string, message  # type: ignore[import-not-found]  # bench/, on sys.path above


@pytest.mark.parametrize("text", ["", "a", "abcd", "héllo ✈", message("load0042", 42, 7)])
def test_cdr_string_is_what_rclpy_serializes_and_what_the_bridge_decodes(text: str) -> None:
    payload = cdr_string(text)
    assert payload == serialize_message(String(data=text))
    assert cdr.string_of(payload) == text
