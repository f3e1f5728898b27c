"""PX4's events (v1.15) worded for an operator, without PX4's event metadata.

PX4 reports arming refusals and its health and arming checks as EVENT messages (see
:mod:`agent.mavlink.libevents`). An event carries only an id, log levels and packed arguments; its
text and the types of its arguments are defined in the metadata file PX4 generates at build time
(``all_events.json``, advertised by COMPONENT_METADATA and fetched over MAVLink FTP). The agent does
not fetch it. Instead the events that explain a refused arm are listed here by name, with PX4's
text: the id is a hash of the name, so a received id is matched without the file. An event not in
the list is reported by its id; one listed without a text by its name.

The checks' events come from PX4's health and arming report and their arguments start with the
navigation modes they affect (uint32) and a health component index (uint8), then the event's own.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from agent.mavlink import libevents

#: Bytes the health and arming report puts before a check event's own arguments.
_CHECK_PREFIX = struct.Struct("<IB")


@dataclass(frozen=True)
class EventInfo:
    """What is known of one PX4 event: its name and, where known, its text."""

    name: str
    #: PX4's text; ``{1}``, ``{2}`` ... are the event's own arguments, unpacked with ``args``.
    text: str | None = None
    args: str = ""
    #: A check event of the health and arming report (its arguments start with modes and index).
    check: bool = True


#: The report's frame (summaries at the protocol level); not reasons themselves.
REPORT_START = libevents.event_id("commander_arming_check_summary")
REPORT_END = libevents.event_id("commander_health_summary")
ARM_DENIED = libevents.event_id("commander_arm_denied_resolve_failures")

_KNOWN = (
    EventInfo(
        "commander_arm_denied_resolve_failures",
        "Arming denied: Resolve system health failures first",
        check=False,
    ),
    EventInfo("check_modes_global_pos", "No valid global position estimate"),
    EventInfo("check_modes_local_pos", "No valid local position estimate"),
    EventInfo("check_modes_local_alt", "No valid altitude estimate"),
    EventInfo("check_modes_home_position", "Home position not set"),
    EventInfo("check_modes_mission", "No valid mission available"),
    EventInfo("check_modes_manual_control", "No manual control input"),
    EventInfo("check_modes_offboard_signal"),
    EventInfo("check_rc_dl_no_dllink", "No connection to the ground control station"),
    EventInfo("check_estimator_gps_fix_too_low", "GPS fix too low"),
    EventInfo("check_estimator_gps_num_sats_too_low"),
    EventInfo("check_estimator_high_accel_bias"),
    EventInfo("check_accel_missing", "Accelerometer sensor {1} missing", "B"),
    EventInfo("check_accel_no_data", "No valid data from Accelerometer {1}", "B"),
    EventInfo("check_gyro_no_data", "No valid data from Gyro {1}", "B"),
    EventInfo("check_mag_no_data", "No valid data from Compass {1}", "B"),
    EventInfo("check_baro_no_data", "No valid data from barometer {1}", "B"),
    EventInfo("check_battery_missing", "Battery {1} missing", "B"),
)
KNOWN: dict[int, EventInfo] = {libevents.event_id(info.name): info for info in _KNOWN}


def describe(event: libevents.EventMessage) -> str:
    """The operator's words for ``event``: PX4's text, or as much as can be said without the
    metadata file."""
    info = KNOWN.get(event.id)
    if info is None:
        level = event.external_level
        level_name = libevents.LOG_LEVELS[level] if level < len(libevents.LOG_LEVELS) else "unknown"
        return (
            f"PX4 event {event.id & 0xFFFFFF:#08x} of component {event.id >> 24} ({level_name}; "
            "its text is only in PX4's event metadata)"
        )
    if info.text is None:
        return f"{info.name} (PX4 event; its text is only in PX4's event metadata)"
    values: tuple = ()
    if info.args:
        offset = _CHECK_PREFIX.size if info.check else 0
        values = struct.unpack_from("<" + info.args, event.arguments, offset)
    return info.text.format(None, *values)


def is_reason(event: libevents.EventMessage) -> bool:
    """An event an operator should read (the report's frame and internal events are not)."""
    return event.external_level <= libevents.LEVEL_WARNING
