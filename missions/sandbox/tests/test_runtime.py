"""The language without drones: subroutines, channels, log, trace, errors and their lines, stops."""

from __future__ import annotations

import time

from fleet.client import FleetClient
from missions.engine.api import Cause, MissionControl, MissionStatus
from missions.engine.tests.support import Run, run, wait_for

SUCCESS = (MissionStatus.FINISHED, Cause.SUCCESS)


def result(outcome: object) -> tuple[object, object]:
    return (outcome.status, outcome.cause)  # type: ignore[attr-defined]


def test_subroutines_run_together_and_wait_returns_when_they_end(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        """
        def work(name, pause):
            sleep(pause)
            log(name, "done")
            return name.upper()

        a, b = run(lambda: work("slow", 0.6), lambda: work("fast", 0.1))
        log("running", a.running, b.running)
        wait(a, b)
        log("finished", a.finished, b.finished, a.result, b.result)
        """,
        bare_fleet,
    )
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts() == ["running True True", "fast done", "slow done", "finished True True SLOW FAST"]
    assert {e["subroutine"] for e in rec.logs} == {"main", "lambda-1", "lambda-2"}


def test_stop_ends_a_subroutine_and_the_mission_goes_on(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        """
        h = run(lambda: sleep(60))
        sleep(0.2)
        stop(h)
        wait(h)
        log("stopped", h.running)
        """,
        bare_fleet,
    )
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts() == ["stopped False"]


def test_a_failing_subroutine_fails_the_mission_and_stops_the_others(bare_fleet: FleetClient) -> None:
    started = time.monotonic()
    outcome, rec = run(
        """
        def patrol():
            while True:
                sleep(0.05)

        def broken():
            sleep(0.3)
            return 1 / 0

        run(patrol, broken)
        sleep(60)
        log("never")
        """,
        bare_fleet,
    )
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.SCRIPT, 7), outcome
    assert outcome.detail == "ZeroDivisionError: division by zero"
    assert "never" not in rec.texts()
    assert time.monotonic() - started < 30  # the sleeping main subroutine was stopped, not waited for


def test_the_mission_ends_when_its_last_subroutine_does(bare_fleet: FleetClient) -> None:
    outcome, rec = run('run(lambda: sleep(0.5), lambda: log("side"))\nlog("main over")\n', bare_fleet)
    assert result(outcome) == SUCCESS, outcome
    assert sorted(rec.texts()) == ["main over", "side"]


def test_reading_a_channel_waits_until_a_subroutine_sets_it(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        """
        def first():
            sleep(0.3)
            log("setting")
            channel.done = "ready"

        def second():
            value = channel.done
            log("got", value)

        wait(*run(second, first))
        """,
        bare_fleet,
    )
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts() == ["setting", "got ready"]


def test_print_and_log_write_the_mission_log(bare_fleet: FleetClient) -> None:
    outcome, rec = run('print("a", 1, 2 * m)\nlog("b", 3 * deg, "c")\nprint("x", "y", sep="-")\n', bare_fleet)
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts() == ["a 1 2 m", "b 3 deg c", "x-y"]


def test_the_trace_records_each_line_per_subroutine_with_its_block(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        """
        x = 1
        h = run(lambda: log("in sub"))
        wait(h)
        y = 2
        """,
        bare_fleet,
        block_map={"1": "blk-x", "4": "blk-y"},
    )
    assert result(outcome) == SUCCESS, outcome
    assert rec.lines("main") == [1, 2, 3, 4]
    blocks = {t["line"]: t["block_id"] for t in rec.traces if t["subroutine"] == "main"}
    assert blocks == {1: "blk-x", 2: None, 3: None, 4: "blk-y"}
    times = [t["at_ms"] for t in rec.traces]
    assert times == sorted(times)


def test_a_busy_loop_is_traced_at_a_bounded_rate_ending_on_its_last_line(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        "n = 0\nwhile n < 200000:\n    n += 1\n    m2 = n\nlog(n)\n", bare_fleet, limits={"trace_rate": 5}
    )
    assert result(outcome) == SUCCESS, outcome
    lines = rec.lines("main")
    assert lines[-1] == 5 and 5 <= len(lines) < 200, lines
    [note] = [t for t in rec.texts("engine") if t.startswith("trace: ")]
    assert "steps over the rate limit were not recorded" in note


def test_a_script_error_names_the_exception_and_its_line(bare_fleet: FleetClient) -> None:
    outcome, _ = run("a = [1, 2]\nb = a[5]\n", bare_fleet)
    assert (outcome.cause, outcome.line, outcome.detail) == (
        Cause.SCRIPT,
        2,
        "IndexError: list index out of range",
    )


def test_mixing_units_in_arithmetic_is_a_script_error(bare_fleet: FleetClient) -> None:
    outcome, _ = run("x = 1\nd = 3 * m + 2 * s\n", bare_fleet)
    assert (outcome.cause, outcome.line) == (Cause.SCRIPT, 2), outcome
    assert "cannot add 2 s (a duration) and a distance" in (outcome.detail or "")


def test_a_bad_dsl_argument_is_a_parse_failure_the_code_cannot_swallow(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        """
        try:
            sleep(3 * m)
        except BaseException:
            log("swallowed")
        log("went on")
        """,
        bare_fleet,
    )
    assert (outcome.cause, outcome.line) == (Cause.CMD_PARSE, 2), outcome
    assert outcome.detail == "sleep must be a duration (e.g. 2 * s), not 3 m (a distance)"
    assert "went on" not in rec.texts()


def test_a_verb_given_something_else_than_a_drone_is_a_parse_failure(bare_fleet: FleetClient) -> None:
    outcome, _ = run('x = 1\narm("drone01")\n', bare_fleet)
    assert (outcome.cause, outcome.line) == (Cause.CMD_PARSE, 2), outcome
    assert "arm: the first argument must be a drone" in (outcome.detail or "")


def test_cancel_stops_a_sleeping_mission(bare_fleet: FleetClient) -> None:
    mission = Run('log("start")\nsleep(600)\nlog("never")\n', bare_fleet)
    mission.wait_log(lambda t: t == "start", "the mission to start")
    mission.control.cancel()
    outcome = mission.wait(30)
    assert (outcome.status, outcome.cause) == (MissionStatus.CANCELLED, Cause.USER), outcome
    assert mission.recorder.statuses[-1]["status"] is MissionStatus.CANCELLED


def test_cancel_stops_a_busy_loop_at_its_next_statement(bare_fleet: FleetClient) -> None:
    mission = Run('log("start")\nwhile True:\n    pass\n', bare_fleet)
    mission.wait_log(lambda t: t == "start", "the mission to start")
    mission.control.cancel()
    assert result(mission.wait(30)) == (MissionStatus.CANCELLED, Cause.USER)


def test_cancel_kills_code_that_never_reaches_a_statement(bare_fleet: FleetClient) -> None:
    mission = Run('log("start")\nx = [i for i in range(10 ** 12)]\n', bare_fleet, limits={"memory_mb": 4096})
    mission.wait_log(lambda t: t == "start", "the mission to start")
    mission.control.cancel()
    assert result(mission.wait(30)) == (MissionStatus.CANCELLED, Cause.USER)


def test_cancel_with_a_cause_ends_with_that_cause(bare_fleet: FleetClient) -> None:
    mission = Run("sleep(600)\n", bare_fleet)
    mission.control.cancel("unexpected")
    assert result(mission.wait(30)) == (MissionStatus.FAILED, Cause.UNEXPECTED)
    other = Run("sleep(600)\n", bare_fleet)
    other.control.cancel("operator pressed stop")
    outcome = other.wait(30)
    assert (outcome.cause, outcome.detail) == (Cause.USER, "operator pressed stop")


def test_the_engine_beats_the_heart_while_the_mission_runs(bare_fleet: FleetClient) -> None:
    beats: list[float] = []
    mission = Run("sleep(600)\n", bare_fleet, control=MissionControl(on_heartbeat=lambda: beats.append(1)))
    wait_for(lambda: len(beats) >= 3, "three heartbeats", 30)
    mission.control.cancel()
    mission.wait(30)
    count = len(beats)
    time.sleep(1.5)
    assert len(beats) == count  # and no more once it is over


def test_a_failing_recorder_does_not_stop_the_mission(bare_fleet: FleetClient) -> None:
    class Flaky:
        def __init__(self) -> None:
            self.finals: list[object] = []

        def status(self, status: MissionStatus, **kwargs: object) -> None:
            self.finals.append(status)

        def log(self, text: str, **kwargs: object) -> None:
            raise RuntimeError("database down")

        def trace(self, **kwargs: object) -> None:
            raise RuntimeError("database down")

        def drones(self, **kwargs: object) -> None: ...

        def plugins(self, plugins: object) -> None: ...

    from missions.engine.api import run_mission
    from missions.engine.tests.support import mission_spec

    recorder = Flaky()
    outcome = run_mission(mission_spec('log("x")\nlog("y")\n'), bare_fleet, recorder, MissionControl())
    assert result(outcome) == SUCCESS
    assert recorder.finals == [MissionStatus.RUNNING, MissionStatus.FINISHED]


def test_the_fleet_asking_about_a_drone_the_mission_does_not_hold_changes_nothing(
    bare_fleet: FleetClient,
) -> None:
    mission = Run('log("start")\nsleep(1)\nlog("end")\n', bare_fleet)
    mission.wait_log(lambda t: t == "start", "the mission to start")
    mission.control.end_requested("drone09", "drone_error", "drone entered error state")
    assert result(mission.wait(30)) == SUCCESS
    assert any("drone09" in t and "no longer holds it" in t for t in mission.recorder.texts("engine"))
