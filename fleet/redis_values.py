"""Replies read from Redis, as the text they are.

Every Fleetdeck connection is opened with ``decode_responses=True``, but redis-py types each reply
``bytes | str`` whatever the connection decodes: these narrow a reply to ``str`` (decoding it, were
a connection opened without that option), so the type checker sees what the code relies on.
"""

from __future__ import annotations

from collections.abc import Iterable


def text(value: bytes | str) -> str:
    return value if isinstance(value, str) else value.decode()


def text_or_none(value: bytes | str | None) -> str | None:
    return None if value is None else text(value)


def texts(values: Iterable[bytes | str | None]) -> list[str | None]:
    return [text_or_none(v) for v in values]
