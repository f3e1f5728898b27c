"""Strict parsers for settings read from the environment (no Django imports but the exception).

A typo in a deployment variable ("DEBUG=ture", "CELERY_CONCURRENCY=four") must stop the process with a
message naming the variable and the value, not silently fall back to a default: every parser raises
:class:`ImproperlyConfigured` on a value it does not understand. Unset or empty means "use the default".
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

from django.core.exceptions import ImproperlyConfigured

_TRUE = frozenset({"1", "true", "yes", "on"})
_FALSE = frozenset({"0", "false", "no", "off"})


def _raw(name: str, environ: Mapping[str, str] | None) -> str | None:
    value = (os.environ if environ is None else environ).get(name)
    if value is None or value.strip() == "":
        return None
    return value.strip()


def _bad(name: str, value: str, expected: str) -> ImproperlyConfigured:
    return ImproperlyConfigured(f"environment variable {name}={value!r} is not {expected}")


def env_str(name: str, default: str, environ: Mapping[str, str] | None = None) -> str:
    """A string setting; surrounding whitespace is stripped."""
    value = _raw(name, environ)
    return default if value is None else value


def env_bool(name: str, default: bool, environ: Mapping[str, str] | None = None) -> bool:
    """A boolean setting: 1/true/yes/on or 0/false/no/off, case-insensitive; anything else is an error."""
    value = _raw(name, environ)
    if value is None:
        return default
    if value.lower() in _TRUE:
        return True
    if value.lower() in _FALSE:
        return False
    raise _bad(name, value, "a boolean (use 1/true/yes/on or 0/false/no/off)")


def env_int(
    name: str,
    default: int,
    environ: Mapping[str, str] | None = None,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
) -> int:
    """An integer setting, optionally bounded (inclusive)."""
    value = _raw(name, environ)
    if value is None:
        return default
    try:
        number = int(value, 10)
    except ValueError:
        raise _bad(name, value, "an integer") from None
    _check_bounds(name, value, number, minimum, maximum)
    return number


def env_float(
    name: str,
    default: float,
    environ: Mapping[str, str] | None = None,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """A finite decimal setting, optionally bounded (inclusive)."""
    value = _raw(name, environ)
    if value is None:
        return default
    try:
        number = float(value)
    except ValueError:
        raise _bad(name, value, "a number") from None
    if not math.isfinite(number):
        raise _bad(name, value, "a finite number")
    _check_bounds(name, value, number, minimum, maximum)
    return number


def env_list(name: str, default: list[str], environ: Mapping[str, str] | None = None) -> list[str]:
    """A comma-separated list setting; empty items are dropped."""
    value = _raw(name, environ)
    if value is None:
        return list(default)
    return [item.strip() for item in value.split(",") if item.strip()]


def _check_bounds(name: str, raw: str, number: float, minimum: float | None, maximum: float | None) -> None:
    if minimum is not None and number < minimum:
        raise _bad(name, raw, f"at least {minimum}")
    if maximum is not None and number > maximum:
        raise _bad(name, raw, f"at most {maximum}")
