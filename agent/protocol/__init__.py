"""The wire protocol shared by the drone agent and the ground: schemas and their codec.

The codec (and jsonschema with it) loads on first use of one of its names, so a process that needs
only the schemas' constants (the mission sandbox) does not pay for the validator at start-up.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from agent.protocol.codec import (
        ProtocolError,
        check_values,
        decode,
        encode,
        loads,
        now_ms,
        parse,
        validate,
        validate_command,
    )

__all__ = [
    "ProtocolError",
    "check_values",
    "decode",
    "encode",
    "loads",
    "now_ms",
    "parse",
    "validate",
    "validate_command",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from agent.protocol import codec

        return getattr(codec, name)
    raise AttributeError(f"module 'agent.protocol' has no attribute {name!r}")
