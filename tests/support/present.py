"""One assertion shared by the tests: a value the test relies on is there."""

from __future__ import annotations

import json
from typing import Any, TypeVar

T = TypeVar("T")


def present(value: T | None, what: str = "the value") -> T:
    """``value``, failing the test when it is None (a Redis key, a record, a status not there)."""
    assert value is not None, f"{what} is missing"
    return value


def stored_json(reply: Any, what: str = "the Redis key") -> Any:
    """The JSON document a Redis reply holds (redis-py types replies ``bytes | str | None``),
    failing the test when the key is missing."""
    return json.loads(present(reply, what))
