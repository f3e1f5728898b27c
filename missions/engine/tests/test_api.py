"""The interface's own rules: specs, limits from the environment, the control's order."""

from __future__ import annotations

import threading

import pytest

from fleet.domain.env import SettingsError
from missions.engine.api import Cause, Limits, MissionControl, MissionSpec


def test_on_end_must_be_one_of_the_three_actions() -> None:
    with pytest.raises(ValueError, match="on_end must be one of hold, return, land, not 'explode'"):
        MissionSpec("m1", "n", "pass", on_end="explode")  # type: ignore[arg-type]


def test_block_ids_are_found_by_line_as_int_or_json_string() -> None:
    spec = MissionSpec("m1", "n", "pass", block_map={"3": "blk-a", 4: "blk-b"})
    assert (spec.block_id(3), spec.block_id(4), spec.block_id(5), spec.block_id(None)) == (
        "blk-a",
        "blk-b",
        None,
        None,
    )


def test_limits_come_from_the_environment_strictly() -> None:
    limits = Limits.from_environ({"FLEETDECK_MISSION_CPU_S": "30", "FLEETDECK_MISSION_MIN_BATTERY": "0.4"})
    assert (limits.cpu_s, limits.min_battery, limits.memory_mb) == (30.0, 0.4, Limits().memory_mb)
    with pytest.raises(SettingsError, match="FLEETDECK_MISSION_MEMORY_MB='lots'"):
        Limits.from_environ({"FLEETDECK_MISSION_MEMORY_MB": "lots"})
    with pytest.raises(ValueError, match=r"Limits\.wall_s must be positive"):
        Limits(wall_s=0)


def test_the_control_hands_events_over_in_order_across_threads() -> None:
    control = MissionControl()
    threads = [threading.Thread(target=control.pause), threading.Thread(target=control.resume)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    control.end_requested("drone01", "manual", "manual mode activated")
    control.cancel()
    kinds = [control.next_event(0.1) for _ in range(4)]
    assert sorted(k.kind for k in kinds[:2]) == ["pause", "resume"]  # type: ignore[union-attr]
    assert (kinds[2].kind, kinds[2].cause, kinds[3].kind) == ("end", Cause.MANUAL, "cancel")  # type: ignore[union-attr]
    assert control.next_event(0.01) is None


def test_the_heartbeat_calls_the_applications_hook() -> None:
    beats = []
    MissionControl(on_heartbeat=lambda: beats.append(1)).heartbeat()
    assert beats == [1]
