"""The table of causes: every cause has its status and message, and the fleet's map onto it."""

from __future__ import annotations

from fleet.domain.events import MissionEndCause
from missions.engine.causes import CAUSES, Cause, MissionStatus, from_fleet


def test_every_cause_has_a_final_status_and_a_message() -> None:
    assert set(CAUSES) == set(Cause)
    for cause in Cause:
        assert cause.status.final, cause
        assert cause.message, cause


def test_only_success_finishes_and_the_user_manual_and_return_cancel() -> None:
    assert [c for c in Cause if c.status is MissionStatus.FINISHED] == [Cause.SUCCESS]
    assert {c for c in Cause if c.status is MissionStatus.CANCELLED} == {
        Cause.USER,
        Cause.MANUAL,
        Cause.RETURN,
    }


def test_every_cause_the_bridge_asks_for_is_a_mission_cause() -> None:
    for cause in MissionEndCause:
        assert from_fleet(cause).value == cause.value


def test_the_limits_each_have_a_cause_naming_them() -> None:
    for name in ("cpu", "memory", "wall", "subroutine", "log", "recursion"):
        assert Cause(f"{name}_limit").status is MissionStatus.FAILED


def test_the_language_reference_lists_every_cause_as_the_table_says() -> None:
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[3] / "docs" / "missions-dsl.md").read_text()
    for cause, (status, message) in CAUSES.items():
        assert f"| `{cause}` | {status} | {message} |" in doc, cause
