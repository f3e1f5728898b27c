"""Verb arguments to wire commands: units, ranges from the wire schema, names in the errors."""

from __future__ import annotations

import pytest

from agent.protocol import validate_command
from missions.dsl import commands
from missions.dsl.errors import CommandParseError
from missions.dsl.units import cm, deg, m, s


def test_every_body_built_is_a_valid_wire_command() -> None:
    bodies = [
        commands.takeoff(None),
        commands.takeoff(50 * cm),
        commands.home(15 * m),
        commands.relative_move({"forward": 10 * m, "left": 2, "up": 1 * m}, 3 * m / s),
        commands.goto(40.63, -8.66, 20.0, 45 * deg, 5 * m / s, keep_yaw=False),
        commands.goto(40.63, -8.66, None, None, None, keep_yaw=False),
        commands.turn(-90.0),
        commands.offboard("velocity_body", {"forward": 2 * m / s, "yaw": 30 * deg / s}),
        commands.offboard("position_ned", {"north": 5 * m, "yaw": -90 * deg}),
        commands.offboard("attitude", {"roll": 5 * deg, "thrust": 0.5}),
    ]
    for body in bodies:
        validate_command(body, body_only=True)


def test_relative_moves_map_directions_to_the_wire_axes() -> None:
    body = commands.relative_move({"forward": 10 * m, "left": 2 * m, "down": 50 * cm}, None)
    assert (body["x"], body["y"], body["z"]) == (-2.0, 10.0, -0.5)
    assert "speed" not in body


def test_yaw_omitted_keeps_the_heading_and_none_faces_the_target() -> None:
    assert "yaw" not in commands.goto(1, 2, None, None, None, keep_yaw=True)
    assert commands.goto(1, 2, None, None, None, keep_yaw=False)["yaw"] is None
    assert commands.goto(1, 2, None, -90 * deg, None, keep_yaw=False)["yaw"] == 270


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: commands.takeoff(0), r"takeoff: alt must be more than 0 m and at most 1000 m, not 0 m"),
        (lambda: commands.takeoff(3 * s), r"takeoff: alt must be a distance"),
        (lambda: commands.relative_move({"forward": 3 * s}, None), r"move: forward must be a distance"),
        (lambda: commands.relative_move({}, None), r"move: give a direction and a distance"),
        (lambda: commands.relative_move({"left": 1, "right": 1}, None), r"add up to no movement"),
        (lambda: commands.relative_move({"up": 20000}, None), r"up/down must be at least -10000 m"),
        (
            lambda: commands.relative_move({"up": 1}, 99 * m / s),
            r"move: speed must be more than 0 m/s and at most 50",
        ),
        (lambda: commands.relative_move({"up": 1}, 3 * m), r"move: speed must be a speed"),
        (lambda: commands.turn(4000), r"turn: the turn must be at least -3600"),
        (
            lambda: commands.offboard("attitude", {"thrust": 2}),
            r"attitude: thrust must be at least 0 and at most 1",
        ),
        (lambda: commands.offboard("velocity_ned", {"speed": 1}), r"velocity_ned: unknown argument speed"),
        (lambda: commands.offboard("velocity_body", {"yaw": 30 * deg}), r"yaw must be an angular speed"),
    ],
)
def test_a_bad_argument_is_a_parse_error_naming_it(build: object, message: str) -> None:
    with pytest.raises(CommandParseError, match=message):
        build()  # type: ignore[operator]


def test_offboard_setpoints_that_hold_wait_only_for_their_start() -> None:
    assert commands.UNTIL["velocity_body"] == "start"
    assert commands.UNTIL["position_ned"] == "end"
    assert commands.UNTIL["move"] == "end"
