"""The plugin registry that a mission's ``enable(name, **params)`` resolves against.

A plugin is trusted code installed with the ground station (never mission code): it is declared by a
:class:`PluginSpec` — an id, a version, a parameter schema with defaults — and validated when it is
registered, so a broken declaration stops the worker at start-up instead of failing a mission later.
When a mission enables it, the engine builds one instance for that mission (``factory(params)``) and
runs it beside the mission's code, in the supervisor process, through a :class:`PluginContext` that
reaches only the drones the mission holds. A monitoring plugin's ``on_telemetry`` is called after every
telemetry message of every drone the mission holds (a drone assigned later is monitored from then on,
a revoked one no longer).

Errors are typed with the mission cause they end a mission with: :class:`PluginMissing` (no such
plugin), :class:`PluginDisabled` (installed but switched off by the operator, or disabled in the
mission while not enabled), :class:`PluginParamError` (a parameter missing, unknown or of the wrong
type). An exception escaping a plugin's callback ends the mission with ``plugin_error``.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

from fleet.domain.env import env_list

_ID = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
_VERSION = re.compile(r"^\d+\.\d+(\.\d+)?$")
_PARAM_TYPES: dict[type, str] = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a parameter the mission must give.
REQUIRED: Any = _Required()


class PluginError(Exception):
    """Base of the registry's errors; ``cause`` is the mission cause it ends a mission with."""

    cause: ClassVar[str] = "plugin_error"


class PluginMissing(PluginError):
    cause = "plugin_missing"


class PluginDisabled(PluginError):
    cause = "plugin_disabled"


class PluginParamError(PluginError):
    cause = "plugin_param"


class PluginDeclarationError(ValueError):
    """A plugin's declaration is invalid: raised at registration, never during a mission."""


@dataclass(frozen=True)
class Param:
    """One input parameter: its type (bool, int, float or str), default, bounds and description.
    A float parameter accepts an integer; nothing else is converted."""

    name: str
    type: type
    default: Any = REQUIRED
    description: str = ""
    minimum: float | None = None
    maximum: float | None = None

    def check(self, value: Any, plugin: str) -> Any:
        """``value`` if it fits, else :class:`PluginParamError` naming the plugin and parameter."""
        where = f"parameter {self.name!r} of plugin {plugin!r}"
        if not self._fits(value):
            raise PluginParamError(f"{where} must be {_PARAM_TYPES[self.type]}, not {value!r}")
        if self.type is float and not math.isfinite(value):
            raise PluginParamError(f"{where} must be a finite number, not {value!r}")
        if self.minimum is not None and value < self.minimum:
            raise PluginParamError(f"{where} must be at least {self.minimum}, not {value!r}")
        if self.maximum is not None and value > self.maximum:
            raise PluginParamError(f"{where} must be at most {self.maximum}, not {value!r}")
        return float(value) if self.type is float else value

    def _fits(self, value: Any) -> bool:
        if self.type is bool:
            return isinstance(value, bool)
        if isinstance(value, bool):  # True is an int to Python, never to a plugin parameter
            return False
        if self.type is float:
            return isinstance(value, int | float)
        return isinstance(value, self.type)

    def describe(self) -> dict[str, Any]:
        """JSON-ready form for the mission record and the docs."""
        body: dict[str, Any] = {
            "name": self.name,
            "type": self.type.__name__,
            "description": self.description,
        }
        if self.default is not REQUIRED:
            body["default"] = self.default
        for bound in ("minimum", "maximum"):
            if getattr(self, bound) is not None:
                body[bound] = getattr(self, bound)
        return body


class PluginContext(Protocol):
    """What the engine gives a plugin instance: the mission it runs beside and only that mission's
    drones. Every method about a drone the mission does not hold raises ``PermissionError``; a command
    that fails ends the mission with ``cmd_exec`` as a command of the mission's code would."""

    @property
    def mission_id(self) -> str: ...

    def drones(self) -> list[str]:
        """Ids of the drones the mission holds now."""
        ...

    def drone(self, drone_id: str) -> dict[str, Any]:
        """The drone's live data as the mission's drone wrapper shows it (``id``, ``state``,
        ``armed``, ``cmd``, ``position``, ``home``, ``battery``, ``heading``, ``speed``, ``sensor``)."""
        ...

    def command(self, drone_id: str, body: dict[str, Any], wait: Literal["start", "end"] = "end") -> str:
        """Send a wire command (``docs/messages.md``) and wait for its first or its terminal status;
        returns that status's state."""
        ...

    def assign(self, requirement: dict[str, Any]) -> str:
        """Give the mission one more drone: ``{"id": ...}``, ``{"sensors": [...]}``,
        ``{"lat": ..., "lon": ...}`` or ``{"any": true}``; returns its id."""
        ...

    def replace(self, drone_id: str) -> str:
        """Replace a drone as the mission's ``replace(d)`` does; returns the new drone's id."""
        ...

    def revoke(self, drone_id: str) -> None: ...

    def log(self, text: str) -> None:
        """A line in the mission's log, attributed to the plugin."""
        ...

    def fail(self, cause: str, detail: str) -> None:
        """End the mission with one of the mission causes."""
        ...


class MissionPlugin(Protocol):
    """One plugin instance, for one mission. Callbacks run on the engine's threads: ``on_telemetry``
    for different drones may run at the same time."""

    def start(self, ctx: PluginContext) -> None: ...

    def on_telemetry(self, ctx: PluginContext, drone_id: str) -> None: ...

    def stop(self, ctx: PluginContext) -> None: ...


@dataclass(frozen=True)
class PluginSpec:
    """A plugin's declaration. ``factory(params)`` builds the instance for one mission from the
    validated parameters (defaults filled in)."""

    id: str
    version: str
    factory: Callable[[Mapping[str, Any]], MissionPlugin]
    params: tuple[Param, ...] = ()
    description: str = ""
    kind: Literal["monitoring"] = "monitoring"
    _by_name: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not _ID.match(self.id):
            raise PluginDeclarationError(f"plugin id {self.id!r} must match {_ID.pattern}")
        if not isinstance(self.version, str) or not _VERSION.match(self.version):
            raise PluginDeclarationError(f"plugin {self.id!r}: version {self.version!r} is not N.N or N.N.N")
        if self.kind != "monitoring":
            raise PluginDeclarationError(f"plugin {self.id!r}: unknown kind {self.kind!r}")
        if not callable(self.factory):
            raise PluginDeclarationError(f"plugin {self.id!r}: factory is not callable")
        by_name: dict[str, Param] = {}
        for param in self.params:
            if param.type not in _PARAM_TYPES:
                raise PluginDeclarationError(
                    f"plugin {self.id!r}: parameter {param.name!r} has type {param.type!r}, "
                    f"not one of bool, int, float, str"
                )
            if not _ID.match(param.name) or param.name in by_name:
                raise PluginDeclarationError(f"plugin {self.id!r}: bad or repeated parameter {param.name!r}")
            if param.default is not REQUIRED:
                try:
                    param.check(param.default, self.id)
                except PluginParamError as exc:
                    raise PluginDeclarationError(f"default: {exc}") from None
            by_name[param.name] = param
        object.__setattr__(self, "_by_name", by_name)

    def resolve(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """The parameters a mission gave, checked, with defaults for the rest."""
        unknown = sorted(set(given) - set(self._by_name))
        if unknown:
            raise PluginParamError(
                f"plugin {self.id!r} has no parameter {', '.join(map(repr, unknown))} "
                f"(it takes: {', '.join(self._by_name) or 'none'})"
            )
        resolved: dict[str, Any] = {}
        for name, param in self._by_name.items():
            if name in given:
                resolved[name] = param.check(given[name], self.id)
            elif param.default is REQUIRED:
                raise PluginParamError(f"plugin {self.id!r} needs parameter {name!r}")
            else:
                resolved[name] = param.default
        return resolved

    def describe(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "version": self.version,
            "kind": self.kind,
            "description": self.description,
            "params": [p.describe() for p in self.params],
        }


class PluginRegistry:
    """The plugins a worker knows, by id; some may be switched off by the operator."""

    def __init__(self, specs: Iterable[PluginSpec] = (), disabled: Iterable[str] = ()):
        self._specs: dict[str, PluginSpec] = {}
        self._disabled = frozenset(disabled)
        for spec in specs:
            self.register(spec)

    def register(self, spec: PluginSpec) -> None:
        """Add a declaration; two plugins with one id are refused, not silently overwritten."""
        if not isinstance(spec, PluginSpec):
            raise PluginDeclarationError(f"{spec!r} is not a PluginSpec")
        if spec.id in self._specs:
            raise PluginDeclarationError(f"two plugins declare the id {spec.id!r}")
        self._specs[spec.id] = spec

    def specs(self) -> list[PluginSpec]:
        return [self._specs[k] for k in sorted(self._specs)]

    def get(self, plugin_id: str) -> PluginSpec:
        spec = self._specs.get(plugin_id)
        if spec is None:
            known = ", ".join(sorted(self._specs)) or "none"
            raise PluginMissing(f"no plugin {plugin_id!r} is loaded (loaded: {known})")
        if plugin_id in self._disabled:
            raise PluginDisabled(f"plugin {plugin_id!r} is switched off on this ground station")
        return spec

    def resolve(self, plugin_id: str, params: Mapping[str, Any]) -> tuple[PluginSpec, dict[str, Any]]:
        """The plugin a mission enables and its checked parameters (raises the typed errors)."""
        spec = self.get(plugin_id)
        return spec, spec.resolve(params)

    @classmethod
    def from_paths(cls, paths: Iterable[str], disabled: Iterable[str] = ()) -> PluginRegistry:
        """Import each ``package.module:NAME`` (a :class:`PluginSpec`), or ``package.module`` whose
        ``PLUGIN`` attribute is one; an import or declaration error raises at once."""
        specs = []
        for path in paths:
            module_name, _, attr = path.partition(":")
            try:
                module = importlib.import_module(module_name)
            except ImportError as exc:
                raise PluginDeclarationError(
                    f"plugin module {module_name!r} cannot be imported: {exc}"
                ) from None
            spec = getattr(module, attr or "PLUGIN", None)
            if not isinstance(spec, PluginSpec):
                raise PluginDeclarationError(f"{path!r} does not name a PluginSpec")
            specs.append(spec)
        return cls(specs, disabled)

    @classmethod
    def from_environ(cls, environ: Mapping[str, str]) -> PluginRegistry:
        """``FLEETDECK_PLUGINS`` (comma-separated paths as :meth:`from_paths`) and
        ``FLEETDECK_PLUGINS_DISABLED`` (comma-separated ids); both empty by default."""
        return cls.from_paths(
            env_list("FLEETDECK_PLUGINS", [], environ), env_list("FLEETDECK_PLUGINS_DISABLED", [], environ)
        )
