"""The wire protocol shared by the drone agent and the ground: schemas and their codec."""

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
