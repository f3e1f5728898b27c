"""The 404/409 rules for commands (docs/reference.md, whether the ground sends a command)."""

from __future__ import annotations

from typing import Any

import pytest

from agent.protocol.schemas import COMMAND_MODES
from fleet.domain.admission import check_command
from fleet.domain.drone import Drone, DroneState, ErrorCode
from fleet.domain.errors import (
    CommandNotAdmitted,
    DroneAssignedToMission,
    DroneConflict,
    DroneInErrorState,
    DroneInManualMode,
    DroneNotFound,
    DroneNotInMission,
    DroneTimedOut,
)
from fleet.domain.events import CommandSource, SourceKind

OPERATOR = CommandSource(SourceKind.USER, "alice")
MISSION_1 = CommandSource.mission("m1")
TELEM = {"armed": False, "landed_state": "on_ground", "flight_mode": "hold"}


def drone(state: DroneState = DroneState.READY, **fields: Any) -> Drone:
    fields.setdefault("telemetry", TELEM)
    return Drone("drone01", registered_ms=0, last_message_ms=1000, state=state, **fields)


def cmd(name: str) -> dict[str, Any]:
    return {"mode": COMMAND_MODES[name], "cmd": name}


@pytest.mark.parametrize("state", [DroneState.READY, DroneState.HOLD, DroneState.ACTIVE])
def test_a_free_drone_in_a_usable_state_takes_any_command(state: DroneState) -> None:
    target = drone(state)
    for name in COMMAND_MODES:
        assert check_command("drone01", target, cmd(name), OPERATOR) is target


def test_an_unknown_drone_is_not_found_whatever_the_command() -> None:
    for name in ("takeoff", "return"):
        with pytest.raises(DroneNotFound, match="no drone 'ghost'") as caught:
            check_command("ghost", None, cmd(name), OPERATOR)
        assert caught.value.code == "drone_not_found"


@pytest.mark.parametrize(
    ("target", "error", "reason"),
    [
        (drone(DroneState.UNKNOWN, timed_out=True), DroneTimedOut, "timed out"),
        (drone(DroneState.UNKNOWN, telemetry=None), DroneTimedOut, "no telemetry yet"),
        (drone(DroneState.ERROR, errors=[ErrorCode.CRITICAL_BATTERY]), DroneInErrorState, "critical battery"),
        (drone(DroneState.ERROR, errors=[ErrorCode.HEALTH_CHECK_FAILED]), DroneInErrorState, "health check"),
        (drone(DroneState.MANUAL, manual=True), DroneInManualMode, "manually"),
        (drone(mission_id="m1"), DroneAssignedToMission, "assigned to mission m1"),
    ],
)
def test_a_drone_that_cannot_take_a_command_is_a_conflict_with_a_reason(
    target: Drone, error: type[DroneConflict], reason: str
) -> None:
    with pytest.raises(error, match=reason) as caught:
        check_command("drone01", target, cmd("takeoff"), OPERATOR)
    assert isinstance(caught.value, DroneConflict)
    assert caught.value.to_dict()["code"] == error.code
    assert caught.value.drone_id == "drone01"


@pytest.mark.parametrize(
    "target",
    [
        drone(DroneState.UNKNOWN, timed_out=True),
        drone(DroneState.ERROR, errors=[ErrorCode.CRITICAL_BATTERY]),
        drone(DroneState.MANUAL, manual=True),
        drone(mission_id="m1"),
    ],
)
def test_return_is_always_admitted(target: Drone) -> None:
    assert check_command("drone01", target, cmd("return"), OPERATOR) is target


def test_the_mission_a_drone_is_assigned_to_may_command_it() -> None:
    target = drone(mission_id="m1")
    assert check_command("drone01", target, cmd("goto"), MISSION_1) is target


def test_another_mission_may_not_command_it() -> None:
    with pytest.raises(DroneAssignedToMission):
        check_command("drone01", drone(mission_id="m1"), cmd("goto"), CommandSource.mission("m2"))


def test_a_mission_may_not_command_a_drone_it_was_not_assigned() -> None:
    with pytest.raises(DroneNotInMission, match="not assigned to mission m1"):
        check_command("drone01", drone(), cmd("goto"), MISSION_1)


def test_even_its_own_mission_cannot_command_a_drone_in_error_but_may_send_it_home() -> None:
    target = drone(DroneState.ERROR, errors=[ErrorCode.CRITICAL_BATTERY], mission_id="m1")
    with pytest.raises(DroneInErrorState):
        check_command("drone01", target, cmd("goto"), MISSION_1)
    assert check_command("drone01", target, cmd("return"), MISSION_1) is target


def test_a_silent_drone_is_refused_before_the_monitor_marks_it_unknown() -> None:
    target = drone(DroneState.HOLD)  # last message at 1000
    assert check_command("drone01", target, cmd("land"), OPERATOR, now_ms=6000, drone_timeout_ms=5000)
    with pytest.raises(DroneTimedOut, match="timed out"):
        check_command("drone01", target, cmd("land"), OPERATOR, now_ms=6001, drone_timeout_ms=5000)


def test_every_refusal_belongs_to_the_one_admission_hierarchy() -> None:
    for error in (DroneNotFound, DroneTimedOut, DroneInErrorState, DroneInManualMode, DroneAssignedToMission):
        assert issubclass(error, CommandNotAdmitted)
    codes = [e.code for e in (DroneNotFound, DroneTimedOut, DroneInErrorState, DroneInManualMode,
                              DroneAssignedToMission, DroneNotInMission)]  # fmt: skip
    assert len(set(codes)) == len(codes)


def test_a_mission_source_always_names_its_mission() -> None:
    with pytest.raises(ValueError, match="mission_id"):
        CommandSource(SourceKind.MISSION, "m1")
    with pytest.raises(ValueError, match="mission_id"):
        CommandSource(SourceKind.USER, "alice", "m1")
