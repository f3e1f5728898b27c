"""Strict parsers for settings read from the environment: the one place for the rules, framework-free.

A typo in a deployment variable ("DEBUG=ture", "FLEETDECK_DRONE_TIMEOUT_MS=5s") must stop the
process with a message naming the variable and the value, not silently fall back to a default
(like healthchecks' ``envbool()``): every parser raises :class:`SettingsError` on a value it does
not understand. Unset or empty means "use the default"; surrounding whitespace is ignored.
Every layer's settings use these: the domain's, the bridge's, the mission engine's and the plugins'
directly; the Django settings through ``webapp.env``, which turns the error into Django's
``ImproperlyConfigured``. Nothing here imports a framework, so any layer may import it.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Mapping
from typing import TypeVar
from urllib.parse import urlsplit, urlunsplit

N = TypeVar("N", int, float)
_TRUE = frozenset({"1", "true", "yes", "on"})
_FALSE = frozenset({"0", "false", "no", "off"})


class SettingsError(ValueError):
    """An environment variable holds a value the ground station cannot use."""

    def __init__(self, variable: str, value: str, expected: str):
        self.variable = variable
        self.value = value
        super().__init__(f"environment variable {variable}={value!r} is not {expected}")


def _raw(name: str, environ: Mapping[str, str] | None) -> str | None:
    value = (os.environ if environ is None else environ).get(name)
    if value is None or value.strip() == "":
        return None
    return value.strip()


def env_str(name: str, default: str, environ: Mapping[str, str] | None = None) -> str:
    """A string setting."""
    value = _raw(name, environ)
    return default if value is None else value


def env_matching(
    name: str, default: str, pattern: re.Pattern[str], expected: str, environ: Mapping[str, str] | None = None
) -> str:
    """A string setting that must match ``pattern`` (``expected`` says what it must be)."""
    value = _raw(name, environ)
    if value is None:
        return default
    if not pattern.match(value):
        raise SettingsError(name, value, expected)
    return value


def env_bool(name: str, default: bool, environ: Mapping[str, str] | None = None) -> bool:
    """1/true/yes/on or 0/false/no/off, case-insensitive; anything else is an error."""
    value = _raw(name, environ)
    if value is None:
        return default
    if value.lower() in _TRUE:
        return True
    if value.lower() in _FALSE:
        return False
    raise SettingsError(name, value, "a boolean (use 1/true/yes/on or 0/false/no/off)")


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
    return _bounded(name, value, _parse(name, value, lambda v: int(v, 10), "an integer"), minimum, maximum)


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
    number = _parse(name, value, float, "a number")
    if not math.isfinite(number):
        raise SettingsError(name, value, "a finite number")
    return _bounded(name, value, number, minimum, maximum)


def env_fraction(name: str, default: float, environ: Mapping[str, str] | None = None) -> float:
    """A number between 0 and 1 (battery thresholds), named so in the error."""
    value = _raw(name, environ)
    if value is None:
        return default
    try:
        number = float(value)
    except ValueError:
        raise SettingsError(name, value, "a number between 0 and 1") from None
    if not 0 <= number <= 1:  # NaN fails both comparisons, so it is refused here too
        raise SettingsError(name, value, "a number between 0 and 1")
    return number


def env_list(name: str, default: list[str], environ: Mapping[str, str] | None = None) -> list[str]:
    """A comma-separated list setting; empty items are dropped."""
    value = _raw(name, environ)
    if value is None:
        return list(default)
    return [item.strip() for item in value.split(",") if item.strip()]


def _parse(name: str, raw: str, convert: Callable[[str], N], expected: str) -> N:
    try:
        return convert(raw)
    except ValueError:
        raise SettingsError(name, raw, expected) from None


def _bounded(name: str, raw: str, number: N, minimum: float | None, maximum: float | None) -> N:
    if minimum is not None and number < minimum:
        raise SettingsError(name, raw, f"at least {minimum}")
    if maximum is not None and number > maximum:
        raise SettingsError(name, raw, f"at most {maximum}")
    return number


def redacted(url: str) -> str:
    """``url`` with its password replaced by ``***``, for banners, logs and error messages."""
    parts = urlsplit(url)
    if parts.password is None:
        return url
    user = parts.username or ""
    host = parts.netloc.rsplit("@", 1)[1]
    return urlunsplit(parts._replace(netloc=f"{user}:***@{host}"))
