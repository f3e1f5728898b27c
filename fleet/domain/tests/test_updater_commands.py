"""Command tracking: currentCommand, the queue, descriptions, audit of sent commands."""

from __future__ import annotations

from typing import Any

from fleet.domain.drone import DroneState
from fleet.domain.events import CommandSent, CommandSource, CommandUpdate, SourceKind
from fleet.domain.tests.factories import (
    command,
    command_status,
    flying,
    kinds,
    lines,
    make_updater,
    system_status,
    telemetry,
)

GOTO_1: dict[str, Any] = {"lat": 40.633579, "lon": -8.660825, "alt": 10.56}


def test_the_first_validation_flight_logs_every_step() -> None:
    updater, clock = make_updater()
    log: list[str] = []

    def feed(events: list) -> None:
        log.extend(lines(events))

    feed(updater.apply_telemetry(telemetry(clock)))
    feed(updater.apply_status(system_status(clock, "connect")))
    feed(updater.apply_status(command_status(clock, "takeoff", "failure", reason="disarmed")))
    feed(updater.apply_status(command_status(clock, "arm", "success")))
    feed(updater.apply_status(command_status(clock, "takeoff", "start", altitude=3.0)))
    feed(updater.apply_status(command_status(clock, "takeoff", "finish")))
    feed(updater.apply_status(command_status(clock, "goto", "start", coords=GOTO_1)))
    feed(updater.apply_status(command_status(clock, "goto", "finish")))
    feed(updater.apply_status(command_status(clock, "velocity_ned", "start")))
    feed(updater.apply_status(command_status(clock, "velocity_ned", "finish")))
    feed(updater.apply_status(command_status(clock, "return", "start", altitude=15.0)))
    feed(updater.apply_status(command_status(clock, "return", "finish")))
    assert log == [
        "Registered",
        "Flight controller system connected",
        "Failure on takeoff: disarmed",
        "Success on arm",
        "Start takeoff with altitude 3.0m",
        "Finish takeoff",
        "Start go to 40.633579, -8.660825 at 10.56m",
        "Finish go to 40.633579, -8.660825 at 10.56m",
        "Start velocity ned",
        "Finish velocity ned",
        "Start return to launch with altitude 15.0m",
        "Finish return to launch",
    ]


def test_the_second_validation_flight_logs_the_cancel_and_the_replaced_goto() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    log: list[str] = []
    for status in [
        command_status(clock, "land", "start"),
        command_status(clock, "land", "cancel"),
        command_status(clock, "cancel", "success"),
        command_status(clock, "goto", "start", coords={"lat": 40.633474, "lon": -8.661052, "alt": 15.38}),
        command_status(clock, "goto", "cancel"),
        command_status(clock, "goto", "start", coords={"lat": 40.634421, "lon": -8.660437, "alt": 15.0}),
        command_status(clock, "goto", "finish"),
        command_status(clock, "land", "start"),
        system_status(clock, "disarm"),
        command_status(clock, "land", "finish"),
    ]:
        log.extend(lines(updater.apply_status(status)))
    assert log == [
        "Start land",
        "Cancel land",
        "Success on cancel",
        "Start go to 40.633474, -8.661052 at 15.38m",
        "Cancel go to 40.633474, -8.661052 at 15.38m",
        "Start go to 40.634421, -8.660437 at 15.0m",
        "Finish go to 40.634421, -8.660437 at 15.0m",
        "Start land",
        "Auto disarmed",
        "Finish land",
    ]


def test_a_started_command_becomes_the_current_command_and_makes_the_drone_active() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock, armed=True))
    events = updater.apply_status(command_status(clock, "takeoff", "start", altitude=3.0, cmdId="c1"))
    drone = updater.drones["drone01"]
    assert drone.current_command is not None
    assert drone.info()["currentCommand"] == {
        "cmd": "takeoff",
        "cmdId": "c1",
        "description": "Takeoff with altitude 3.0m",
        "timestamp": clock.now,
    }
    assert drone.state is DroneState.ACTIVE
    assert (
        CommandUpdate(
            "drone01",
            clock.now,
            "takeoff",
            "c1",
            "start",
            "Takeoff with altitude 3.0m",
            None,
            False,
            {"alt": 3.0},
        )
        in events
    )


def test_finishing_the_command_clears_it_and_reports_a_terminal_update() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords=GOTO_1, cmdId="c1"))
    events = updater.apply_status(command_status(clock, "goto", "finish", cmdId="c1"))
    update = next(e for e in events if isinstance(e, CommandUpdate))
    assert (update.state, update.terminal, update.cmd_id) == ("finish", True, "c1")
    assert updater.drones["drone01"].current_command is None
    assert updater.drones["drone01"].state is DroneState.HOLD


def test_the_updates_of_a_sent_goto_carry_its_target_for_the_map() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    sent = command(clock, "goto", cmdId="g1", speed=3.0, **GOTO_1)
    updater.record_command(sent, CommandSource(SourceKind.USER, "olga"))
    # The agent's start names no coordinates: the sent command provides them.
    events = updater.apply_status(command_status(clock, "goto", "start", cmdId="g1"))
    update = next(e for e in events if isinstance(e, CommandUpdate))
    assert update.params == {**GOTO_1, "speed": 3.0}


def test_every_end_state_clears_the_matching_command() -> None:
    for state in ("finish", "cancel", "stop"):
        updater, clock = make_updater()
        updater.apply_telemetry(flying(clock))
        updater.apply_status(command_status(clock, "velocity_ned", "start", cmdId="v"))
        updater.apply_status(command_status(clock, "velocity_ned", state, cmdId="v"))
        assert updater.drones["drone01"].current_command is None, state


def test_a_goto_sent_during_takeoff_is_queued_then_started() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock, landed_state="taking_off", flight_mode="takeoff"))
    updater.apply_status(command_status(clock, "takeoff", "start", altitude=10, cmdId="t"))
    events = updater.apply_status(
        command_status(
            clock, "goto", "queued", coords={"lat": 40.634421, "lon": -8.660437, "alt": 15}, cmdId="g"
        )
    )
    assert lines(events) == ["Queued go to 40.634421, -8.660437 at 15.0m"]
    drone = updater.drones["drone01"]
    assert drone.current_command is not None and drone.current_command.cmd == "takeoff"
    assert drone.info()["queuedCommand"] == "Go to 40.634421, -8.660437 at 15.0m"
    updater.apply_status(command_status(clock, "takeoff", "finish", cmdId="t"))
    assert drone.state is DroneState.ACTIVE  # the queued goto is still to run
    # The agent's start of a queued goto may carry no coordinates: the queued record provides them.
    assert lines(updater.apply_status(command_status(clock, "goto", "start", cmdId="g"))) == [
        "Start go to 40.634421, -8.660437 at 15.0m"
    ]
    assert drone.queued_command is None
    assert drone.current_command is not None and drone.current_command.cmd_id == "g"


def test_cancelling_a_queued_goto_keeps_the_takeoff_running() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "takeoff", "start", altitude=10))
    updater.apply_status(command_status(clock, "goto", "queued", coords=GOTO_1))
    updater.apply_status(command_status(clock, "goto", "cancel"))
    drone = updater.drones["drone01"]
    assert drone.queued_command is None
    assert drone.current_command is not None and drone.current_command.cmd == "takeoff"


def test_a_failure_to_start_does_not_end_the_running_command_of_the_same_name() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords=GOTO_1, cmdId="g1"))
    updater.apply_status(command_status(clock, "goto", "failure", cmdId="g2", reason="rejected"))
    updater.apply_status(command_status(clock, "goto", "failure", reason="rejected"))
    drone = updater.drones["drone01"]
    assert drone.current_command is not None and drone.current_command.cmd_id == "g1"


def test_a_status_matched_by_cmd_id_ignores_a_command_of_the_same_name_with_another_id() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords=GOTO_1, cmdId="g1"))
    updater.apply_status(command_status(clock, "goto", "finish", cmdId="other"))
    assert updater.drones["drone01"].current_command is not None


def test_a_new_start_replaces_the_current_command() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    updater.apply_status(command_status(clock, "goto", "start", coords=GOTO_1))
    updater.apply_status(command_status(clock, "land", "start"))
    assert updater.drones["drone01"].current_command.cmd == "land"  # type: ignore[union-attr]


def test_sent_commands_are_logged_with_their_sender_and_describe_later_statuses() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock))
    alice = CommandSource(SourceKind.USER, "alice")
    events = updater.record_command(command(clock, "turn", deg=90, cmdId="t1"), alice)
    assert events[0] == CommandSent("drone01", clock.now, "turn", "t1", "Turn by 90.0°", alice)
    assert events[1].text == "Sent turn by 90.0° (by user alice)"  # type: ignore[union-attr]
    assert events[1].source == alice  # type: ignore[union-attr]
    # A failure carries no parameters: the sent command provides them.
    failure = command_status(clock, "turn", "failure", cmdId="t1", reason="not in air")
    assert lines(updater.apply_status(failure)) == ["Failure on turn by 90.0°: not in air"]


def test_a_takeoff_start_without_altitude_uses_the_sent_altitude() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock, armed=True))
    updater.record_command(command(clock, "takeoff", alt=5, cmdId="c9"), CommandSource.mission("m1"))
    events = updater.apply_status(command_status(clock, "takeoff", "start", cmdId="c9"))
    assert lines(events) == ["Start takeoff with altitude 5.0m"]


def test_the_memory_of_sent_commands_is_bounded() -> None:
    from fleet.domain.updater import SENT_MEMORY

    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    source = CommandSource(SourceKind.TOKEN, "ci")
    for i in range(SENT_MEMORY + 10):
        updater.record_command(command(clock, "takeoff", alt=1, cmdId=f"c{i}"), source)
    assert len(updater._sent["drone01"]) == SENT_MEMORY
    assert "c0" not in updater._sent["drone01"]


def test_sending_to_a_drone_never_seen_is_refused() -> None:
    import pytest

    from fleet.domain.errors import DroneNotFound

    updater, clock = make_updater()
    with pytest.raises(DroneNotFound):
        updater.record_command(command(clock, "arm", "ghost"), CommandSource(SourceKind.USER, "a"))


def test_an_automatic_offboard_stop_ends_the_running_offboard_command() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(flying(clock, flight_mode="offboard"))
    updater.apply_status(command_status(clock, "velocity_body", "start"))
    assert updater.drones["drone01"].state is DroneState.ACTIVE
    events = updater.apply_status(system_status(clock, "stop_offboard"))
    assert lines(events) == ["Auto stopped offboard"]
    assert updater.drones["drone01"].current_command is None
    assert kinds(events)[-1] == "StateChanged"


def test_a_failure_for_an_unknown_command_is_logged_not_raised() -> None:
    updater, clock = make_updater()
    updater.apply_telemetry(telemetry(clock))
    events = updater.apply_status(command_status(clock, "do_flip", "failure", reason="unknown command"))
    assert lines(events) == ["Failure on do flip: unknown command"]
