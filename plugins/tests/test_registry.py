"""The plugin registry: declarations validated at registration, parameters at enable."""

from __future__ import annotations

from typing import Any

import pytest

from plugins.registry import (
    REQUIRED,
    Param,
    PluginDeclarationError,
    PluginDisabled,
    PluginMissing,
    PluginParamError,
    PluginRegistry,
    PluginSpec,
)


class Nothing:
    def __init__(self, params: Any):
        self.params = params

    def start(self, ctx: Any) -> None: ...

    def on_telemetry(self, ctx: Any, drone_id: str) -> None: ...

    def stop(self, ctx: Any) -> None: ...


REPLACEMENT = PluginSpec(
    "replacement",
    "1.0",
    Nothing,
    (
        Param("min_battery", float, 0.25, minimum=0, maximum=1),
        Param("drainage", float, 0.0002),
        Param("label", str),
    ),
)


def test_parameters_get_their_defaults_and_are_checked() -> None:
    registry = PluginRegistry([REPLACEMENT])
    spec, params = registry.resolve("replacement", {"label": "x", "drainage": 1})
    assert spec is REPLACEMENT
    assert params == {"min_battery": 0.25, "drainage": 1.0, "label": "x"}


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ({}, "needs parameter 'label'"),
        ({"label": "x", "min_battery": 2}, "must be at most 1"),
        ({"label": "x", "min_battery": "low"}, "must be a number"),
        ({"label": "x", "min_battery": True}, "must be a number"),
        ({"label": 3}, "must be a string"),
        ({"label": "x", "speed": 3}, "has no parameter 'speed'"),
        ({"label": "x", "drainage": float("nan")}, "finite"),
    ],
)
def test_a_bad_parameter_is_a_plugin_param_error(given: dict[str, Any], message: str) -> None:
    with pytest.raises(PluginParamError, match=message):
        PluginRegistry([REPLACEMENT]).resolve("replacement", given)


def test_a_plugin_not_loaded_is_missing_and_one_switched_off_is_disabled() -> None:
    registry = PluginRegistry([REPLACEMENT], disabled=["replacement"])
    with pytest.raises(PluginMissing, match="no plugin 'relay' is loaded"):
        registry.get("relay")
    with pytest.raises(PluginDisabled, match="switched off"):
        registry.get("replacement")
    assert PluginMissing.cause == "plugin_missing" and PluginDisabled.cause == "plugin_disabled"


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: PluginSpec("Bad Id", "1.0", Nothing), "plugin id"),
        (lambda: PluginSpec("ok", "one", Nothing), "version"),
        (lambda: PluginSpec("ok", "1.0", Nothing, (Param("a", list),)), "has type"),
        (lambda: PluginSpec("ok", "1.0", Nothing, (Param("a", int, "x"),)), "default"),
        (lambda: PluginSpec("ok", "1.0", Nothing, (Param("a", int), Param("a", int))), "repeated"),
        (lambda: PluginRegistry([REPLACEMENT, REPLACEMENT]), "two plugins declare the id"),
    ],
)
def test_a_bad_declaration_is_refused_at_registration(build: Any, message: str) -> None:
    with pytest.raises(PluginDeclarationError, match=message):
        build()


def test_plugins_load_from_dotted_paths_in_the_environment() -> None:
    registry = PluginRegistry.from_environ({"FLEETDECK_PLUGINS": "plugins.tests.test_registry:REPLACEMENT"})
    assert [s.id for s in registry.specs()] == ["replacement"]
    with pytest.raises(PluginDeclarationError, match="cannot be imported"):
        PluginRegistry.from_environ({"FLEETDECK_PLUGINS": "plugins.nowhere"})
    assert REPLACEMENT.describe()["params"][2] == {"name": "label", "type": "str", "description": ""}
    assert REQUIRED is not None
