"""MAVLink messages and fields that pymavlink 2.4's dialects lack, encoded for sending.

The firmwares fill MAVLink 2 extension fields the bundled dialect does not define (MISSION_COUNT
and MISSION_ACK ``opaque_id``, MISSION_CURRENT's mission state and plan ids, TIMESYNC's target) and
send messages it does not know at all (PROTOCOL_VERSION). Extensions follow the base payload and do
not change the CRC extra byte, so a message is packed from the dialect's own fields plus the extra
bytes; a receiver whose dialect lacks them reads the base message as before.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAVLINK_MSG_ID_PROTOCOL_VERSION = 300
PROTOCOL_VERSION_CRC_EXTRA = 217
#: MAVLink 2, and the oldest and newest protocol versions spoken (PROTOCOL_VERSION fields).
PROTOCOL_VERSION = (200, 100, 200)


class RawMessage(mavlink.MAVLink_message):
    """A message given as its id, CRC extra and payload bytes."""

    def __init__(self, msg_id: int, name: str, crc_extra: int, payload: bytes):
        super().__init__(msg_id, name)
        self._crc_extra = crc_extra
        self._payload_bytes = payload

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self._crc_extra, self._payload_bytes, force_mavlink1=force_mavlink1)


def with_extensions(msg: mavlink.MAVLink_message, fmt: str, *values: Any) -> RawMessage:
    """``msg`` (scalar fields only) followed by extension fields packed with ``fmt`` (no ``<``)."""
    base = msg.unpacker.pack(*(getattr(msg, name) for name in msg.ordered_fieldnames))
    return RawMessage(msg.id, msg.msgname, msg.crc_extra, base + struct.pack("<" + fmt, *values))


def protocol_version(spec_hash: bytes = bytes(8), library_hash: bytes = bytes(8)) -> RawMessage:
    """PROTOCOL_VERSION (300): version, min and max version, then the two 8-byte git hashes."""
    payload = struct.pack("<HHH8s8s", *PROTOCOL_VERSION, spec_hash, library_hash)
    return RawMessage(
        MAVLINK_MSG_ID_PROTOCOL_VERSION, "PROTOCOL_VERSION", PROTOCOL_VERSION_CRC_EXTRA, payload
    )
