"""MAVLink's events protocol (libevents) where pymavlink's dialects lack it.

PX4 (v1.14 and later) reports arming refusals and its health and arming checks as EVENT messages
(id 410) instead of STATUSTEXT. pymavlink 2.4's dialects have no definition of EVENT, so they would
hand the frames over undecoded, without CRC check and without their source; :func:`register` adds
the message to a dialect so it is checked and decoded like any other, and :func:`event_message`
also encodes one (the simulator's PX4 sends them).

The layout is MAVLink's common definition: on the wire ``id`` (uint32), ``event_time_boot_ms``
(uint32), ``sequence`` (uint16), ``destination_component``, ``destination_system``,
``log_levels`` (uint8 each) and ``arguments`` (40 bytes, little-endian values packed back to back,
their types known only from the event's definition); CRC extra 160. An event id is the sending
component's number (1: the autopilot) in its top 8 bits over the low 24 bits of the 32-bit FNV-1a
hash of the event's name, so an id can be matched against names known in advance without the
firmware's event metadata file.
"""

from __future__ import annotations

import struct
from types import ModuleType
from typing import Any

MAVLINK_MSG_ID_EVENT = 410
EVENT_CRC_EXTRA = 160
ARGUMENTS_LEN = 40
#: The component number PX4 puts in the ids of its own events.
AUTOPILOT_COMPONENT = 1
#: Names of the 4-bit log levels in ``log_levels`` (low nibble: external, high: internal).
LOG_LEVELS = (
    "emergency",
    "alert",
    "critical",
    "error",
    "warning",
    "notice",
    "info",
    "debug",
    "protocol",
    "disabled",
)
LEVEL_CRITICAL = LOG_LEVELS.index("critical")
LEVEL_ERROR = LOG_LEVELS.index("error")
LEVEL_WARNING = LOG_LEVELS.index("warning")
LEVEL_INFO = LOG_LEVELS.index("info")
LEVEL_PROTOCOL = LOG_LEVELS.index("protocol")

_FNV_OFFSET = 0x811C9DC5
_FNV_PRIME = 0x01000193


def fnv1a_32(text: str) -> int:
    """The 32-bit FNV-1a hash of ``text``'s UTF-8 bytes."""
    value = _FNV_OFFSET
    for byte in text.encode():
        value = ((value ^ byte) * _FNV_PRIME) & 0xFFFFFFFF
    return value


def event_id(name: str, component: int = AUTOPILOT_COMPONENT) -> int:
    """The id an event called ``name`` has on the wire."""
    return (component << 24) | (fnv1a_32(name) & 0xFFFFFF)


def log_levels(external: int, internal: int | None = None) -> int:
    """The ``log_levels`` byte; the internal level defaults to the external one."""
    return ((external if internal is None else internal) << 4) | external


class EventMessage:
    """EVENT (410)'s fields and encoding, shaped like the classes pymavlink generates from a
    definition; :func:`message_class` combines it with a dialect's message base class."""

    id = MAVLINK_MSG_ID_EVENT
    msgname = "EVENT"
    fieldnames = [
        "destination_component",
        "destination_system",
        "id",
        "event_time_boot_ms",
        "sequence",
        "log_levels",
        "arguments",
    ]
    ordered_fieldnames = [
        "id",
        "event_time_boot_ms",
        "sequence",
        "destination_component",
        "destination_system",
        "log_levels",
        "arguments",
    ]
    fieldtypes = ["uint8_t", "uint8_t", "uint32_t", "uint32_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"event_time_boot_ms": "ms"}
    native_format = bytearray(b"<IIHBBBB")
    #: Position of each field (definition order) in the unpacked wire tuple.
    orders = [3, 4, 0, 1, 2, 5, 6]
    lengths = [1, 1, 1, 1, 1, 1, 1]
    array_lengths = [0, 0, 0, 0, 0, 0, ARGUMENTS_LEN]
    crc_extra = EVENT_CRC_EXTRA
    unpacker = struct.Struct(f"<IIHBBB{ARGUMENTS_LEN}s")
    instance_field = None
    instance_offset = -1

    def __init__(  # noqa: PLR0917 - the message's own field order, as pymavlink's decoder calls it
        self,
        destination_component: int,
        destination_system: int,
        id: int,
        event_time_boot_ms: int,
        sequence: int,
        log_levels: int,
        arguments: bytes = b"",
    ):
        # The dialect's MAVLink_message, which message_class() puts after this class in the MRO.
        super().__init__(EventMessage.id, EventMessage.msgname)  # type: ignore[call-arg]
        self._fieldnames = EventMessage.fieldnames
        self._instance_field = EventMessage.instance_field
        self._instance_offset = EventMessage.instance_offset
        self.destination_component = destination_component
        self.destination_system = destination_system
        self.id = id
        self.event_time_boot_ms = event_time_boot_ms
        self.sequence = sequence
        self.log_levels = log_levels
        # The decoder strips trailing zero bytes; the arguments are always 40 bytes here.
        self.arguments = bytes(arguments)[:ARGUMENTS_LEN].ljust(ARGUMENTS_LEN, b"\x00")

    @property
    def external_level(self) -> int:
        """The log level meant for the operator (0 emergency ... 8 protocol)."""
        return self.log_levels & 0x0F

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.id,
            self.event_time_boot_ms,
            self.sequence,
            self.destination_component,
            self.destination_system,
            self.log_levels,
            self.arguments,
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)  # type: ignore[attr-defined]


_CLASSES: dict[str, type] = {}


def message_class(dialect: ModuleType) -> type:
    """EVENT as a message class of the pymavlink ``dialect`` module (one per dialect)."""
    cls = _CLASSES.get(dialect.__name__)
    if cls is None:
        cls = type("MAVLink_event_message", (EventMessage, dialect.MAVLink_message), {})
        _CLASSES[dialect.__name__] = cls
    return cls


def event_message(dialect: ModuleType, *fields: Any) -> EventMessage:
    """An EVENT to send through ``dialect``'s encoder (fields in the definition's order)."""
    return message_class(dialect)(*fields)


def register(dialect: ModuleType) -> None:
    """Teach the pymavlink ``dialect`` to check and decode EVENT; idempotent."""
    dialect.mavlink_map.setdefault(MAVLINK_MSG_ID_EVENT, message_class(dialect))
