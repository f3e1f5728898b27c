"""``enable``/``disable`` against the plugin registry, with plugins defined here: every plugin
cause, and what the mission records."""

from __future__ import annotations

from typing import Any

from fleet.client import FleetClient
from missions.engine.api import Cause, MissionStatus
from missions.engine.tests.support import run
from plugins.registry import Param, PluginContext, PluginRegistry, PluginSpec


class Recording:
    """A plugin that logs what happens to it."""

    def __init__(self, params: Any):
        self.params = dict(params)

    def start(self, ctx: PluginContext) -> None:
        ctx.log(f"started with {sorted(self.params.items())} for {ctx.mission_id[:2]}")

    def on_telemetry(self, ctx: PluginContext, drone_id: str) -> None: ...

    def stop(self, ctx: PluginContext) -> None:
        ctx.log("stopped")


class Broken(Recording):
    def start(self, ctx: PluginContext) -> None:
        raise RuntimeError("cannot reach the relay")


RECORDING = PluginSpec(
    "recording", "1.2", Recording, (Param("threshold", float, 0.25), Param("label", str, "x"))
)
BROKEN = PluginSpec("broken", "0.1", Broken)


def registry(disabled: tuple[str, ...] = ()) -> PluginRegistry:
    return PluginRegistry([RECORDING, BROKEN], disabled=disabled)


def test_an_enabled_plugin_starts_with_its_defaults_and_stops_with_the_mission(
    bare_fleet: FleetClient,
) -> None:
    outcome, rec = run('enable("recording", threshold=0.5)\nlog("mission")\n', bare_fleet, plugins=registry())
    assert (outcome.status, outcome.cause) == (MissionStatus.FINISHED, Cause.SUCCESS), outcome
    assert rec.texts("plugin:recording") == [
        "started with [('label', 'x'), ('threshold', 0.5)] for t-",
        "stopped",
    ]
    assert rec.plugin_updates == [
        [{"id": "recording", "version": "1.2", "params": {"threshold": 0.5, "label": "x"}}],
        [],
    ]


def test_disable_stops_the_plugin(bare_fleet: FleetClient) -> None:
    outcome, rec = run(
        'enable("recording")\ndisable("recording")\nlog("after")\n', bare_fleet, plugins=registry()
    )
    assert outcome.cause is Cause.SUCCESS, outcome
    assert rec.texts("plugin:recording")[-1] == "stopped"
    assert rec.plugin_updates[-1] == []


def test_a_plugin_that_is_not_loaded_is_missing(bare_fleet: FleetClient) -> None:
    outcome, _ = run('x = 1\nenable("relay")\n', bare_fleet, plugins=registry())
    assert (outcome.cause, outcome.line) == (Cause.PLUGIN_MISSING, 2), outcome
    assert "no plugin 'relay' is loaded (loaded: broken, recording)" in (outcome.detail or "")


def test_a_bad_parameter_is_a_plugin_param_failure(bare_fleet: FleetClient) -> None:
    outcome, _ = run('enable("recording", threshold="high")\n', bare_fleet, plugins=registry())
    assert (outcome.cause, outcome.line) == (Cause.PLUGIN_PARAM, 1), outcome
    assert "parameter 'threshold' of plugin 'recording' must be a number" in (outcome.detail or "")


def test_a_plugin_switched_off_by_the_operator_is_disabled(bare_fleet: FleetClient) -> None:
    outcome, _ = run('enable("recording")\n', bare_fleet, plugins=registry(disabled=("recording",)))
    assert outcome.cause is Cause.PLUGIN_DISABLED, outcome


def test_disabling_a_plugin_that_is_not_enabled_is_plugin_disabled(bare_fleet: FleetClient) -> None:
    outcome, _ = run('disable("recording")\n', bare_fleet, plugins=registry())
    assert (outcome.cause, outcome.line) == (Cause.PLUGIN_DISABLED, 1), outcome


def test_a_plugin_that_fails_is_a_plugin_error(bare_fleet: FleetClient) -> None:
    outcome, _ = run('enable("broken")\nlog("after")\n', bare_fleet, plugins=registry())
    assert (outcome.cause, outcome.line) == (Cause.PLUGIN_ERROR, 1), outcome
    assert "RuntimeError: cannot reach the relay" in (outcome.detail or "")
