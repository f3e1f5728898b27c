"""Bad input never kills the agent: each gets a failure status (when addressed to us) and a log."""

from __future__ import annotations

import json
import logging

import pytest

from agent.control import CommandWorker
from agent.control.tests.fakes import Rig
from agent.protocol import now_ms


@pytest.fixture
def rig() -> Rig:
    return Rig()


def _send_raw(rig: Rig, obj: dict) -> None:
    rig.core.handle_raw_command(json.dumps(obj))


def test_invalid_json_is_logged_and_counted_without_a_status(
    rig: Rig, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        rig.core.handle_raw_command('{"droneId": "drone01", ')
    assert rig.states() == []
    assert rig.core.counters["unreadable_command"] == 1
    assert "invalid JSON" in caplog.text


def test_a_command_without_a_drone_id_is_logged_and_counted(rig: Rig) -> None:
    _send_raw(rig, {"mode": "action", "cmd": "arm", "timestamp": 1})
    assert rig.states() == []
    assert rig.core.counters["unaddressed_command"] == 1


def test_commands_for_other_drones_are_ignored_silently(rig: Rig, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO):
        rig.send("arm", drone="drone02")
    assert rig.states() == []
    assert rig.fc.calls == []
    assert rig.core.counters["other_drone"] == 1
    assert "drone02" not in caplog.text


def test_an_unknown_command_fails_with_the_reason(rig: Rig) -> None:
    _send_raw(rig, {"droneId": "drone01", "timestamp": 1, "mode": "action", "cmd": "fly", "cmdId": "f"})
    assert rig.states() == [("fly", "failure")]
    assert "cmd" in rig.last()["reason"]
    assert rig.last()["cmdId"] == "f"


@pytest.mark.parametrize(
    ("message", "field"),
    [
        ({"mode": "action", "cmd": "goto", "lon": -8.6}, "lat"),
        ({"mode": "action", "cmd": "goto", "lat": 91, "lon": -8.6}, "lat"),
        ({"mode": "action", "cmd": "takeoff", "alt": -5}, "alt"),
        ({"mode": "action", "cmd": "takeoff", "altitude": 5}, "altitude"),
        ({"mode": "custom", "cmd": "turn"}, "deg"),
        ({"mode": "offboard", "cmd": "arm"}, "mode"),
        ({"mode": "offboard", "cmd": "attitude", "thrust": 2}, "thrust"),
    ],
)
def test_bad_parameters_fail_naming_the_field(rig: Rig, message: dict, field: str) -> None:
    rig.send("arm")
    rig.take()
    _send_raw(rig, {"droneId": "drone01", "timestamp": 1, **message})
    assert rig.states() == [(message["cmd"], "failure")]
    assert field in rig.last()["reason"]
    assert rig.fc.names() == ["arm"]


def test_nan_is_refused_naming_the_field(rig: Rig) -> None:
    rig.send("arm")
    rig.take()
    rig.core.handle_raw_command(
        '{"droneId": "drone01", "timestamp": 1, "cmdId": "n", "mode": "action", "cmd": "goto", '
        '"lat": NaN, "lon": 1}'
    )
    assert rig.states() == [("goto", "failure")]
    assert rig.last()["reason"] == "lat: must be a finite number"
    assert rig.last()["cmdId"] == "n"
    assert rig.fc.names() == ["arm"]


def test_an_oversized_message_is_dropped_unread(rig: Rig) -> None:
    rig.core.handle_raw_command("x" * 70_000)
    rig.core.handle_raw_command("[1, 2, 3]")
    assert rig.states() == []
    assert rig.core.counters["unreadable_command"] == 1
    assert rig.core.counters["unaddressed_command"] == 1


def test_nesting_deeper_than_the_parser_can_go_is_dropped_and_counted(
    rig: Rig, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        rig.core.handle_raw_command("[" * 20_000 + "]" * 20_000)
    assert rig.states() == []
    assert rig.core.counters["unreadable_command"] == 1
    assert "nested too deeply" in caplog.text


def test_deep_nesting_in_a_command_for_us_fails_naming_it(rig: Rig) -> None:
    deep = "[" * 900 + "]" * 900
    rig.core.handle_raw_command(
        f'{{"droneId": "drone01", "timestamp": 1, "cmdId": "d", "mode": "action", "cmd": "arm", "x": {deep}}}'
    )
    assert rig.states() == [("arm", "failure")]
    assert "nest" in rig.last()["reason"]


def test_a_cmd_id_that_is_itself_invalid_is_not_echoed(rig: Rig) -> None:
    _send_raw(rig, {"droneId": "drone01", "timestamp": 1, "mode": "action", "cmd": "arm", "cmdId": 7})
    assert rig.states() == [("arm", "failure")]
    assert "cmdId" not in rig.last()


def test_a_non_string_cmd_fails_as_unknown(rig: Rig) -> None:
    _send_raw(rig, {"droneId": "drone01", "timestamp": 1, "mode": "action", "cmd": ["arm"]})
    assert rig.states() == [("unknown", "failure")]


def test_an_exception_in_the_core_is_caught_by_the_worker(rig: Rig) -> None:
    def boom() -> None:
        raise RuntimeError("driver bug")

    rig.fc.arm = boom  # type: ignore[method-assign]
    worker = CommandWorker(rig.core, tick_period_s=0.01)
    worker.start()
    try:
        worker.submit(
            "command",
            json.dumps({"droneId": "drone01", "timestamp": now_ms(), "mode": "action", "cmd": "arm"}),
        )
        worker.submit("heartbeat", "not json")
        worker.submit(
            "command",
            json.dumps({"droneId": "drone01", "timestamp": now_ms(), "mode": "action", "cmd": "land"}),
        )
        for _ in range(200):
            if rig.states():
                break
            import time

            time.sleep(0.01)
    finally:
        worker.stop()
    assert rig.core.counters["errors"] == 1
    assert rig.states() == [("land", "failure")]
    assert not worker._thread.is_alive()
