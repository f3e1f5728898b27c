"""The guard functions and builtins mission code runs with (RestrictedPython calls them).

The policy (:mod:`missions.sandbox.policy`) rewrites ``a.b`` into ``_getattr_(a, "b")``, ``a.b = c``
into ``_write_(a).b = c`` and so on; these functions decide. The rules:

- no attribute starting with ``_``, none of the frame/code/traceback/generator introspection
  attributes, no ``str.format``/``format_map`` (their field syntax walks attributes), whatever the
  object, however the name was built (``getattr(x, "_" + "_class__")`` too);
- the importable modules are filtered views: their public functions, classes and constants, never a
  module they import themselves (``statistics.sys`` would lead to every module of the process);
- writes only to lists, dicts, sets, the mission's own class instances and the ``channel``;
- the builtins are plain data and iteration helpers; the dangerous ones (``type``, ``open``,
  ``eval`` …) are present only to raise :class:`SecurityViolation` naming themselves, so an attempt
  ends the mission with cause ``security`` rather than a confusing ``NameError``.

Breaking any rule raises :class:`SecurityViolation`.
"""

from __future__ import annotations

import builtins
import math
import operator
import random
import statistics
import types
from collections.abc import Callable
from typing import Any

from RestrictedPython.Guards import guarded_iter_unpack_sequence, guarded_unpack_sequence, safe_builtins
from RestrictedPython.transformer import INSPECT_ATTRIBUTES

from missions.dsl.errors import SecurityViolation
from missions.sandbox.policy import ALLOWED_MODULES

_FORMAT_METHODS = frozenset({"format", "format_map"})


class MissionClass(type):
    """The metaclass of every class mission code defines: marks its instances as writable."""


class ModuleView:
    """A filtered, read-only view of an allowed module."""

    __slots__ = ("_members", "_module")

    def __init__(self, module: types.ModuleType):
        # Only what the module defines itself: statistics also holds collections.namedtuple,
        # functools.reduce and the module sys, none of which a mission needs or should reach.
        members = {
            name: value
            for name, value in vars(module).items()
            if not name.startswith("_")
            and not isinstance(value, types.ModuleType)
            and getattr(value, "__module__", None) in (None, module.__name__)
        }
        object.__setattr__(self, "_members", members)
        object.__setattr__(self, "_module", module.__name__)

    def __getattr__(self, name: str) -> Any:
        try:
            return self._members[name]
        except KeyError:
            raise SecurityViolation(f"{self._module}.{name} is not available to missions") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise SecurityViolation(f"missions may not change the module {self._module}")

    def __repr__(self) -> str:
        return f"<module {self._module}>"


MODULES: dict[str, ModuleView] = {m.__name__: ModuleView(m) for m in (math, random, statistics)}
assert set(MODULES) == ALLOWED_MODULES


def guarded_getattr(obj: Any, name: Any, *default: Any) -> Any:
    """``_getattr_`` and the mission's ``getattr``."""
    if type(name) is not str:
        raise SecurityViolation(f"attribute names must be text, not {type(name).__name__}")
    if name.startswith("_"):
        raise SecurityViolation(f'attribute "{name}" starts with "_": missions may not use it')
    if name in INSPECT_ATTRIBUTES:
        raise SecurityViolation(f'attribute "{name}" is introspection missions may not use')
    if name in _FORMAT_METHODS and (isinstance(obj, str) or (isinstance(obj, type) and issubclass(obj, str))):
        raise SecurityViolation(f"str.{name}() is not available to missions (use f-strings)")
    if isinstance(obj, ModuleView):
        return getattr(obj, name)
    return getattr(obj, name, *default)


def guarded_hasattr(obj: Any, name: Any) -> bool:
    try:
        guarded_getattr(obj, name)
    except AttributeError:
        return False
    return True


def _writable(obj: Any) -> bool:
    return (
        type(obj) in (list, dict, set)
        or isinstance(type(obj), MissionClass)
        or getattr(type(obj), "_mission_writable", False)
    )


def guarded_write(obj: Any) -> Any:
    """``_write_``: the object itself when missions may change it, else a refusal."""
    if _writable(obj):
        return obj
    raise SecurityViolation(f"missions may not change attributes or items of {_name(obj)}")


def guarded_setattr(obj: Any, name: str, value: Any) -> None:
    guarded_getattr_name_check(name)
    setattr(guarded_write(obj), name, value)


def guarded_delattr(obj: Any, name: str) -> None:
    guarded_getattr_name_check(name)
    delattr(guarded_write(obj), name)


def guarded_getattr_name_check(name: Any) -> None:
    if type(name) is not str or name.startswith("_"):
        raise SecurityViolation(f"attribute name {name!r} is not available to missions")


def guarded_getitem(obj: Any, key: Any) -> Any:
    if isinstance(obj, ModuleView | type):
        raise SecurityViolation(f"missions may not index {_name(obj)}")
    return obj[key]


def guarded_import(
    name: str, globals: Any = None, locals: Any = None, fromlist: Any = (), level: int = 0
) -> ModuleView:
    if level != 0 or name not in MODULES:
        allowed = ", ".join(sorted(MODULES))
        raise SecurityViolation(f'importing "{name}" is not allowed (missions may import {allowed})')
    return MODULES[name]


def apply(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``_apply_``: calls written with ``*args`` or ``**kwargs``."""
    return fn(*args, **kwargs)


_INPLACE: dict[str, Callable[[Any, Any], Any]] = {
    "+=": operator.iadd, "-=": operator.isub, "*=": operator.imul, "/=": operator.itruediv,
    "//=": operator.ifloordiv, "%=": operator.imod, "**=": operator.ipow, "<<=": operator.ilshift,
    ">>=": operator.irshift, "|=": operator.ior, "^=": operator.ixor, "&=": operator.iand,
    "@=": operator.imatmul,
}  # fmt: skip


def inplacevar(op: str, target: Any, value: Any) -> Any:
    """``_inplacevar_``: ``x += y`` and its siblings."""
    return _INPLACE[op](target, value)


def _forbidden(name: str) -> Callable[..., Any]:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise SecurityViolation(f"{name}() is not available to missions")

    refuse.__name__ = name
    return refuse


#: Builtins that exist only to refuse themselves.
FORBIDDEN_BUILTINS = (
    "type", "object", "open", "eval", "exec", "compile", "globals", "locals", "vars", "dir",
    "input", "breakpoint", "memoryview", "super", "classmethod", "staticmethod", "property",
    "help", "exit", "quit", "bytearray", "format",
)  # fmt: skip
_EXTRA_BUILTINS = (
    "all", "any", "dict", "enumerate", "filter", "frozenset", "iter", "list", "map", "max", "next",
    "reversed", "set", "sorted", "sum", "tuple", "zip", "bytes",
)  # fmt: skip


def mission_builtins() -> dict[str, Any]:
    """The ``__builtins__`` of mission code."""
    result = {k: v for k, v in safe_builtins.items() if not k.startswith("_")}
    result.update({name: getattr(builtins, name) for name in _EXTRA_BUILTINS})
    result.update({name: _forbidden(name) for name in FORBIDDEN_BUILTINS})
    result.update(
        {
            "__build_class__": builtins.__build_class__,
            "__import__": guarded_import,
            "getattr": guarded_getattr,
            "hasattr": guarded_hasattr,
            "setattr": guarded_setattr,
            "delattr": guarded_delattr,
        }
    )
    return result


def guard_globals() -> dict[str, Any]:
    """The guard functions RestrictedPython's rewritten code calls, and what class statements need."""
    return {
        "__builtins__": mission_builtins(),
        "__metaclass__": MissionClass,
        "__name__": "mission",
        "_getattr_": guarded_getattr,
        "_getitem_": guarded_getitem,
        "_getiter_": iter,
        "_iter_unpack_sequence_": guarded_iter_unpack_sequence,
        "_unpack_sequence_": guarded_unpack_sequence,
        "_write_": guarded_write,
        "_apply_": apply,
        "_inplacevar_": inplacevar,
    }


def _name(obj: Any) -> str:
    return repr(obj) if isinstance(obj, ModuleView) else f"a {type(obj).__name__}"
