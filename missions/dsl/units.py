"""Units as types: distances, angles, durations and speeds, never a bare float once parsed.

A quantity keeps its value in the base unit (metres, degrees, seconds, metres per second) and only
combines with what makes sense: ``3 * m + 20 * cm``, ``10 * m / s``, ``2 * (45 * deg)``. A bare
number where a quantity is expected is taken in the base unit (metres, degrees, seconds, m/s), as
mission authors write ``takeoff(d, 5)``. Anything else (a duration where a distance belongs, a
distance plus an angle) is an error naming what was wrong. ``float()`` of a quantity is refused on
purpose: ``math.sin(a)`` must be written ``math.sin(a.rad)``, never silently in degrees.
"""

from __future__ import annotations

import builtins
import math
from typing import Any, ClassVar

from missions.dsl.errors import CommandParseError, UnitError

Number = int | float


def is_number(value: Any) -> bool:
    """An int or float that is not a bool (``True * m`` is a bug, not one metre)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


class Quantity:
    """A value of one kind in its base unit. Immutable; subclasses fix the kind."""

    __slots__ = ("_value",)
    _value: float  # set once, in __init__ (instances are immutable)
    kind: ClassVar[str] = "quantity"
    base: ClassVar[str] = ""
    #: How to read the quantity as a plain number, for the error that refuses ``float()``.
    hint: ClassVar[str] = ""

    def __init__(self, value: Number):
        if not is_number(value) or not math.isfinite(value):
            raise UnitError(f"a {self.kind} needs a finite number, not {value!r}")
        object.__setattr__(self, "_value", float(value))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"a {self.kind} cannot be changed")

    @property
    def value(self) -> float:
        """The number in the base unit."""
        return self._value

    # -- arithmetic ------------------------------------------------------------------------------
    def _same(self, other: Any, op: str) -> float:
        """``other``'s value if it is of this kind or a bare number (base unit), else UnitError."""
        if type(other) is type(self) or (isinstance(other, Quantity) and other.kind == self.kind):
            return other.value
        if is_number(other):
            return float(other)
        raise UnitError(f"cannot {op} {describe(other)} and a {self.kind} ({self})")

    def _make(self, value: float) -> Quantity:
        return KINDS[self.kind](value)

    def __add__(self, other: Any) -> Quantity:
        return self._make(self._value + self._same(other, "add"))

    __radd__ = __add__

    def __sub__(self, other: Any) -> Quantity:
        return self._make(self._value - self._same(other, "subtract"))

    def __rsub__(self, other: Any) -> Quantity:
        return self._make(self._same(other, "subtract") - self._value)

    def __mul__(self, other: Any) -> Quantity:
        if is_number(other):
            return self._make(self._value * other)
        if isinstance(other, Quantity) and {self.kind, other.kind} == {"speed", "duration"}:
            return Distance(self._value * other.value)
        raise UnitError(f"cannot multiply a {self.kind} ({self}) by {describe(other)}")

    def __rmul__(self, other: Any) -> Quantity:
        return self.__mul__(other)

    def __truediv__(self, other: Any) -> Any:
        if is_number(other):
            if other == 0:
                raise ZeroDivisionError(f"{self} divided by zero")
            return self._make(self._value / other)
        if isinstance(other, Quantity) and other.kind == self.kind:
            if other.value == 0:
                raise ZeroDivisionError(f"{self} divided by a zero {other.kind}")
            return self._value / other.value  # a ratio: a plain number
        if self.kind in _RATES and isinstance(other, Duration):
            if other.value == 0:
                raise ZeroDivisionError(f"{self} divided by a zero duration")
            return _RATES[self.kind](self._value / other.value)
        raise UnitError(f"cannot divide a {self.kind} ({self}) by {describe(other)}")

    def __rtruediv__(self, other: Any) -> Any:
        raise UnitError(f"cannot divide {describe(other)} by a {self.kind} ({self})")

    def __neg__(self) -> Quantity:
        return self._make(-self._value)

    def __pos__(self) -> Quantity:
        return self

    def __abs__(self) -> Quantity:
        return self._make(abs(self._value))

    def __float__(self) -> float:
        raise UnitError(f"{self} has a unit: write {self.hint} for a plain number")

    # -- comparisons -----------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if isinstance(other, Quantity):
            return other.kind == self.kind and other.value == self._value
        return is_number(other) and float(other) == self._value  # type: ignore[arg-type]

    def __hash__(self) -> int:
        return hash((self.kind, self._value))

    def __lt__(self, other: Any) -> bool:
        return self._value < self._same(other, "compare")

    def __le__(self, other: Any) -> bool:
        return self._value <= self._same(other, "compare")

    def __gt__(self, other: Any) -> bool:
        return self._value > self._same(other, "compare")

    def __ge__(self, other: Any) -> bool:
        return self._value >= self._same(other, "compare")

    def __round__(self, ndigits: int | None = None) -> Quantity:
        return self._make(round(self._value, ndigits or 0))

    def __str__(self) -> str:
        return f"{self._value:g} {self.base}"

    def __repr__(self) -> str:
        return str(self)

    def __format__(self, spec: str) -> str:
        return f"{format(self._value, spec)} {self.base}" if spec else str(self)


class Distance(Quantity):
    __slots__ = ()
    kind = "distance"
    base = "m"
    hint = "d.m"

    @property
    def m(self) -> float:
        return self._value

    @property
    def cm(self) -> float:
        return self._value * 100

    @property
    def km(self) -> float:
        return self._value / 1000


class Angle(Quantity):
    """Degrees, clockwise (a heading is clockwise from North)."""

    __slots__ = ()
    kind = "angle"
    base = "deg"
    hint = "a.deg or a.rad"

    @property
    def deg(self) -> float:
        return self._value

    @property
    def rad(self) -> float:
        return math.radians(self._value)


class Heading(Angle):
    """An absolute direction (``north`` … ``west``): turning *to* it, never *by* it."""

    __slots__ = ("_name",)
    _name: str

    def __init__(self, value: Number, name: str):
        super().__init__(value)
        object.__setattr__(self, "_name", name)

    def __repr__(self) -> str:
        return self._name


class Duration(Quantity):
    __slots__ = ()
    kind = "duration"
    base = "s"
    hint = "t.s"

    @property
    def s(self) -> float:
        return self._value

    @property
    def min(self) -> float:
        return self._value / 60


class Speed(Quantity):
    __slots__ = ()
    kind = "speed"
    base = "m/s"
    hint = "v.mps"

    @property
    def mps(self) -> float:
        return self._value


class AngularSpeed(Quantity):
    """Degrees per second, clockwise positive (``90 * deg / s``)."""

    __slots__ = ()
    kind = "angular speed"
    base = "deg/s"
    hint = "w.dps"

    @property
    def dps(self) -> float:
        return self._value


class _Minute(Duration):
    """The unit ``min`` (60 s); called, it is Python's ``min()``, which the unit's name shadows."""

    __slots__ = ()

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return builtins.min(*args, **kwargs)

    def __repr__(self) -> str:
        return "min"


KINDS: dict[str, type[Quantity]] = {
    "distance": Distance,
    "angle": Angle,
    "duration": Duration,
    "speed": Speed,
    "angular speed": AngularSpeed,
}
#: What a quantity divided by a duration is.
_RATES: dict[str, type[Quantity]] = {"distance": Speed, "angle": AngularSpeed}

# The units a mission writes.
m = Distance(1)
cm = Distance(0.01)
km = Distance(1000)
deg = Angle(1)
rad = Angle(math.degrees(1))
s = Duration(1)
min = _Minute(60)
h = Duration(3600)

north = Heading(0, "north")
east = Heading(90, "east")
south = Heading(180, "south")
west = Heading(270, "west")

UNITS: dict[str, Quantity] = {
    "m": m, "cm": cm, "km": km, "deg": deg, "rad": rad, "s": s, "min": min, "h": h,
    "north": north, "east": east, "south": south, "west": west,
}  # fmt: skip


def describe(value: Any) -> str:
    """How an error message names a value: ``3 s (a duration)``, ``'abc' (text)``."""
    if isinstance(value, Quantity):
        return f"{value} (a {value.kind})"
    if value is None:
        return "None"
    if isinstance(value, bool):
        return f"{value} (a boolean)"
    if is_number(value):
        return f"{value!r}"
    if isinstance(value, str):
        return f"{value!r} (text)"
    return f"a {type(value).__name__}"


def _coerce(value: Any, cls: type[Quantity], what: str, example: str) -> float:
    if isinstance(value, cls):
        return value.value
    if is_number(value):
        if not math.isfinite(value):
            raise CommandParseError(f"{what} must be a finite {cls.kind}, not {value!r}")
        return float(value)
    article = "an" if cls.kind[0] in "aeiou" else "a"
    raise CommandParseError(f"{what} must be {article} {cls.kind} (e.g. {example}), not {describe(value)}")


def to_metres(value: Any, what: str) -> float:
    """``value`` as metres: a distance, or a bare number of metres; else cmd_parse naming ``what``."""
    return _coerce(value, Distance, what, "5 * m")


def to_degrees(value: Any, what: str) -> float:
    return _coerce(value, Angle, what, "90 * deg")


def to_seconds(value: Any, what: str) -> float:
    return _coerce(value, Duration, what, "2 * s")


def to_mps(value: Any, what: str) -> float:
    return _coerce(value, Speed, what, "3 * m / s")


def to_dps(value: Any, what: str) -> float:
    return _coerce(value, AngularSpeed, what, "30 * deg / s")
