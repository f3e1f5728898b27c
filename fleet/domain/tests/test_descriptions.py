from __future__ import annotations

import pytest

from agent.protocol import schemas
from fleet.domain import descriptions as d
from fleet.domain.descriptions import LogLevel

GOTO = {"lat": 40.633579, "lon": -8.660825, "alt": 10.5600004}


@pytest.mark.parametrize(
    ("state", "cmd", "params", "reason", "expected"),
    [
        # The first validation flight (docs/reference.md)
        ("failure", "takeoff", {}, "disarmed", "Failure on takeoff: disarmed"),
        ("success", "arm", {}, None, "Success on arm"),
        ("start", "takeoff", {"alt": 3}, None, "Start takeoff with altitude 3.0m"),
        ("finish", "takeoff", {"alt": 3}, None, "Finish takeoff"),
        ("start", "goto", GOTO, None, "Start go to 40.633579, -8.660825 at 10.56m"),
        ("finish", "goto", GOTO, None, "Finish go to 40.633579, -8.660825 at 10.56m"),
        ("start", "velocity_ned", {}, None, "Start velocity ned"),
        ("finish", "velocity_ned", {}, None, "Finish velocity ned"),
        ("start", "return", {"alt": 15}, None, "Start return to launch with altitude 15.0m"),
        ("finish", "return", {"alt": 15}, None, "Finish return to launch"),
        # The second validation flight
        ("start", "land", {}, None, "Start land"),
        ("cancel", "land", {}, None, "Cancel land"),
        ("success", "cancel", {}, None, "Success on cancel"),
        ("cancel", "goto", {"lat": 40.633474, "lon": -8.661052, "alt": 15.38}, None,
         "Cancel go to 40.633474, -8.661052 at 15.38m"),
        ("queued", "goto", {"lat": 40.634421, "lon": -8.660437, "alt": 15}, None,
         "Queued go to 40.634421, -8.660437 at 15.0m"),
        ("stop", "velocity_body", {}, None, "Stop velocity body"),
    ],
)  # fmt: skip
def test_command_statuses_read_as_the_reference_log(
    state: str, cmd: str, params: dict, reason: str | None, expected: str
) -> None:
    assert d.describe_command_status(state, cmd, params, reason)[1] == expected


def test_a_failure_is_a_warning_and_every_other_command_state_is_information() -> None:
    assert d.describe_command_status("failure", "takeoff", {}, "disarmed")[0] is LogLevel.WARN
    for state in set(schemas.COMMAND_STATES) - {"failure"}:
        assert d.describe_command_status(state, "land", {})[0] is LogLevel.INFO


@pytest.mark.parametrize("cmd", schemas.COMMAND_MODES)
@pytest.mark.parametrize("state", schemas.COMMAND_STATES)
def test_every_command_in_every_state_has_a_description(cmd: str, state: str) -> None:
    level, text = d.describe_command_status(state, cmd, {})
    assert text.startswith(d.COMMAND_STATE_VERBS[state] + " ")
    assert d.COMMAND_NAMES[cmd] in text
    assert level in LogLevel


def test_the_current_command_is_described_capitalised_with_its_start_detail() -> None:
    assert d.describe_command("takeoff", {"alt": 3.0}) == "Takeoff with altitude 3.0m"
    assert d.describe_command("goto", GOTO) == "Go to 40.633579, -8.660825 at 10.56m"
    assert d.describe_command("return", {}) == "Return to launch"


def test_a_goto_without_altitude_still_shows_its_coordinates() -> None:
    assert d.describe_command("goto", {"lat": 1, "lon": 2}) == "Go to 1.000000, 2.000000"


def test_custom_commands_show_what_was_asked() -> None:
    assert d.describe_command("turn", {"deg": 90}) == "Turn by 90.0°"
    assert d.describe_command("move", {"x": 10, "y": 5.0, "z": -3}) == "Move by x=10.0m y=5.0m z=-3.0m"
    assert d.describe_command("move", GOTO) == "Move to 40.633579, -8.660825 at 10.56m"


def test_altitudes_never_print_minus_zero() -> None:
    assert d.describe_command("takeoff", {"alt": -0.001}) == "Takeoff with altitude 0.0m"


def test_status_parameters_come_from_coords_and_altitude() -> None:
    assert d.status_params({"coords": {"lat": 1.0, "lon": 2.0, "alt": 3.0}}) == {
        "lat": 1.0,
        "lon": 2.0,
        "alt": 3.0,
    }
    assert d.status_params({"altitude": 10}) == {"alt": 10}
    assert d.status_params({}) == {}


@pytest.mark.parametrize(
    ("state", "expected", "level"),
    [
        ("connect", "Flight controller system connected", LogLevel.INFO),
        ("disconnect", "Flight controller system disconnected", LogLevel.WARN),
        ("disarm", "Auto disarmed", LogLevel.INFO),
        ("return", "Auto return to launch", LogLevel.WARN),
        ("stop_offboard", "Auto stopped offboard", LogLevel.WARN),
        ("start_manual", "Start manual mode", LogLevel.INFO),
        ("stop_manual", "Stop manual mode", LogLevel.INFO),
        ("link_loss", "Lost link with ground station", LogLevel.WARN),
    ],
)
def test_every_system_state_has_its_reference_text(state: str, expected: str, level: LogLevel) -> None:
    assert d.describe_system_status("system", state) == (level, expected)


def test_the_system_state_table_covers_the_protocol() -> None:
    assert set(d.SYSTEM_STATE_TEXT) == set(schemas.SYSTEM_STATES)
    assert set(d.COMMAND_NAMES) == set(schemas.COMMAND_MODES)
    assert set(d.COMMAND_STATE_VERBS) == set(schemas.COMMAND_STATES)


def test_a_link_loss_says_what_the_drone_did() -> None:
    assert d.describe_system_status("system", "link_loss", "return")[1] == (
        "Lost link with ground station, returning to launch"
    )


def test_another_component_is_named_in_its_line() -> None:
    assert d.describe_system_status("camera", "disconnect") == (LogLevel.WARN, "camera: disconnect")


def test_ground_events_read_as_the_reference_log() -> None:
    assert d.REGISTERED == "Registered"
    assert d.TIMED_OUT == "Stopped receiving messages from drone"
    assert d.describe_sensor_detected("temperature") == "Detected temperature sensor"
    assert d.describe_health_failure([]) == "Failed health check"
    assert d.describe_health_failure(["homePos", "globalPos"]) == "Failed health check: homePos, globalPos"
    assert d.describe_battery("critical_battery", 0.04) == "Critical battery level (4%)"
    assert d.describe_reconnection(12_345) == "Reconnected after 12.3s without messages"


def test_log_lines_have_the_reference_format() -> None:
    line = d.format_log_line(1_611_517_455_369, LogLevel.INFO, "drone01", "Registered")
    assert line == "2021-01-24 19:44:15,369 INFO drone01 - Registered"
    assert d.format_log_line(1_611_517_455_005, LogLevel.WARN, "d", "x").startswith(
        "2021-01-24 19:44:15,005 WARN"
    )


def test_a_command_the_protocol_does_not_know_is_described_as_sent() -> None:
    assert d.describe_command_status("failure", "do_flip", {}, "unknown command") == (
        LogLevel.WARN,
        "Failure on do flip: unknown command",
    )
