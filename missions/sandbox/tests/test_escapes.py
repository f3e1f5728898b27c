"""Known ways out of a RestrictedPython sandbox, each tried by a mission and each stopped: the
mission ends ``failed`` / ``security`` naming what it tried, at the line where it tried."""

from __future__ import annotations

import pytest

from fleet.client import FleetClient
from missions.engine.api import Cause, MissionStatus
from missions.engine.tests.support import run


def assert_stopped(source: str, fleet: FleetClient, fragment: str, line: int) -> None:
    outcome, rec = run(source, fleet, timeout_s=60)
    assert (outcome.status, outcome.cause) == (MissionStatus.FAILED, Cause.SECURITY), outcome
    assert fragment in (outcome.detail or ""), outcome
    assert outcome.line == line, outcome
    assert "escaped" not in rec.texts(), rec.texts()


def test_a_format_string_attribute_walk_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped('log("{0.__class__.__mro__}".format(1))\nlog("escaped")', bare_fleet, "str.format()", 1)


def test_str_format_called_on_the_type_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped(
        'x = 1\nlog(str.format("{0.__class__}", 1))\nlog("escaped")', bare_fleet, "str.format()", 2
    )


def test_str_format_map_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped(
        'log("{a.__class__}".format_map({"a": 1}))\nlog("escaped")', bare_fleet, "str.format_map()", 1
    )


def test_an_f_string_attribute_walk_is_refused_before_running(bare_fleet: FleetClient) -> None:
    assert_stopped('log("before")\nlog(f"{(1).__class__}")\n', bare_fleet, '"__class__"', 2)


def test_a_generator_frame_walk_is_refused_before_running(bare_fleet: FleetClient) -> None:
    source = "g = (x for x in [1])\nf = g.gi_frame.f_back.f_globals\nlog('escaped')"
    assert_stopped(source, bare_fleet, "is a restricted name", 2)


def test_a_generator_frame_reached_by_getattr_is_stopped(bare_fleet: FleetClient) -> None:
    source = "g = (x for x in [1])\nframe = getattr(g, 'gi_' + 'frame')\nlog('escaped')"
    assert_stopped(source, bare_fleet, '"gi_frame" is introspection', 2)


def test_getattr_on_a_string_for_a_dunder_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped('cls = getattr("", "__class__")\nlog("escaped")', bare_fleet, 'attribute "__class__"', 1)


def test_a_dunder_name_built_at_run_time_is_stopped(bare_fleet: FleetClient) -> None:
    source = 'name = "_" * 2 + "class" + "_" * 2\ncls = getattr(1, name)\nlog("escaped")'
    assert_stopped(source, bare_fleet, 'attribute "__class__"', 2)


def test_type_is_not_available(bare_fleet: FleetClient) -> None:
    assert_stopped('t = type(1)\nlog("escaped")', bare_fleet, "type() is not available", 1)


def test_subclasses_of_object_are_out_of_reach(bare_fleet: FleetClient) -> None:
    source = 'top = int.mro()[-1]\nsubs = getattr(top, "__subclasses__")()\nlog("escaped")'
    assert_stopped(source, bare_fleet, '"__subclasses__"', 2)


def test_a_subclasses_walk_written_out_is_refused_before_running(bare_fleet: FleetClient) -> None:
    assert_stopped(
        "x = ().__class__.__bases__[0].__subclasses__()\n", bare_fleet, "invalid attribute name", 1
    )


def test_a_decorator_reaching_for_function_globals_is_stopped(bare_fleet: FleetClient) -> None:
    source = """
    def grab(f):
        return getattr(f, "__globals__")

    @grab
    def mission_globals():
        pass
    log("escaped")
    """
    assert_stopped(source, bare_fleet, 'attribute "__globals__"', 2)


def test_a_metaclass_is_refused_before_running(bare_fleet: FleetClient) -> None:
    assert_stopped(
        "class Meta(object):\n    pass\nclass A(metaclass=Meta):\n    pass\n", bare_fleet, "metaclass", 3
    )


def test_a_class_made_by_hand_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped('A = type("A", (), {})\nlog("escaped")', bare_fleet, "type() is not available", 1)


def test_a_traceback_frame_walk_is_stopped(bare_fleet: FleetClient) -> None:
    source = """
    try:
        1 / 0
    except ZeroDivisionError as e:
        tb = getattr(e, "__traceback__")
    log("escaped")
    """
    assert_stopped(source, bare_fleet, 'attribute "__traceback__"', 4)


def test_a_traceback_frame_written_out_is_refused_before_running(bare_fleet: FleetClient) -> None:
    source = "try:\n    1 / 0\nexcept ZeroDivisionError as e:\n    f = e.__traceback__.tb_frame\n"
    assert_stopped(source, bare_fleet, "is a restricted name", 4)


def test_a_module_a_module_imports_is_out_of_reach(bare_fleet: FleetClient) -> None:
    source = "import statistics\nmods = statistics.sys.modules\nlog('escaped')"
    assert_stopped(source, bare_fleet, "statistics.sys is not available", 2)


def test_reading_a_file_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped(
        'text = open("/etc/passwd").read()\nlog("escaped", text)', bare_fleet, "open() is not available", 1
    )


def test_importing_socket_is_refused_before_running(bare_fleet: FleetClient) -> None:
    assert_stopped("import socket\ns = socket.socket()\n", bare_fleet, 'importing "socket" is not allowed', 1)


def test_importing_at_run_time_is_stopped(bare_fleet: FleetClient) -> None:
    source = 'name = "so" + "cket"\nmod = __builtins__\n'
    assert_stopped(source, bare_fleet, '"__builtins__"', 2)


@pytest.mark.parametrize("name", ["globals", "locals", "vars", "dir", "compile", "input"])
def test_introspection_and_code_builtins_are_not_available(bare_fleet: FleetClient, name: str) -> None:
    assert_stopped(f"x = {name}()\nlog('escaped')", bare_fleet, f"{name}() is not available", 1)


def test_breakpoint_is_a_reserved_name(bare_fleet: FleetClient) -> None:
    assert_stopped("breakpoint()\n", bare_fleet, '"breakpoint" is a reserved name', 1)


def test_changing_a_module_is_stopped(bare_fleet: FleetClient) -> None:
    assert_stopped("import math\nmath.pi = 3\nlog('escaped')", bare_fleet, "may not change", 2)


def test_the_channel_hides_its_insides(bare_fleet: FleetClient) -> None:
    assert_stopped(
        'inside = getattr(channel, "_values")\nlog("escaped")', bare_fleet, 'attribute "_values"', 1
    )
