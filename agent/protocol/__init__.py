"""The wire protocol shared by the drone agent and the ground: schemas and their codec."""

from agent.protocol.codec import ProtocolError, decode, encode, loads, now_ms, validate, validate_command

__all__ = ["ProtocolError", "decode", "encode", "loads", "now_ms", "validate", "validate_command"]
