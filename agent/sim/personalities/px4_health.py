"""PX4's health and arming report, sent the way v1.15 sends it.

PX4 runs its health and arming checks continuously and reports them when their result changes (at
most every 2 s) or when asked with MAV_CMD_RUN_PREARM_CHECKS: an EVENT ``commander_arming_check_summary``,
one EVENT per failing check, an EVENT ``commander_health_summary``, then, for the checks that still
have one, the older "Preflight Fail: ..." STATUSTEXT. A refused arm itself is only the EVENT
``commander_arm_denied_resolve_failures``: nothing is re-reported, so a client that connected after
the last report learns the reasons only by asking for a new one.

Event names and texts are PX4's (its HealthAndArmingChecks sources). A check event's arguments
start with the navigation modes it affects (uint32; here every mode) and the health component
index (uint8; not modelled, 0), followed by the event's own arguments.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.mavlink import libevents

#: PX4's minimum interval between two unrequested reports, seconds.
MIN_REPORT_INTERVAL_S = 2.0
ALL_MODES = 0xFFFFFFFF


@dataclass(frozen=True)
class CheckEvent:
    """One failing check as PX4 reports it."""

    name: str
    #: The event's text with its arguments filled in.
    message: str
    #: The event's own arguments, packed little-endian.
    args: bytes = b""
    #: The STATUSTEXT PX4 also sends for this check, where it still sends one.
    legacy_text: str | None = None


NO_GLOBAL_POSITION = CheckEvent("check_modes_global_pos", "No valid global position estimate")
#: The simulator's check names (``not_ready`` and the ``health_fail`` faults) as PX4's events.
CHECK_EVENTS: dict[str, tuple[CheckEvent, ...]] = {
    "not_ready": (NO_GLOBAL_POSITION, CheckEvent("check_modes_home_position", "Home position not set")),
    "gps": (
        CheckEvent(
            "check_estimator_gps_fix_too_low",
            "GPS fix too low",
            legacy_text="Preflight Fail: GPS fix too low",
        ),
        NO_GLOBAL_POSITION,
    ),
    "ekf": (NO_GLOBAL_POSITION,),
    "accel": (CheckEvent("check_accel_no_data", "No valid data from Accelerometer 0", b"\x00"),),
    "gyro": (
        CheckEvent(
            "check_gyro_no_data",
            "No valid data from Gyro 0",
            b"\x00",
            "Preflight Fail: No valid data from Gyro 0",
        ),
    ),
    "mag": (
        CheckEvent(
            "check_mag_no_data",
            "No valid data from Compass 0",
            b"\x00",
            "Preflight Fail: No valid data from Compass 0",
        ),
    ),
    "baro": (
        CheckEvent(
            "check_baro_no_data",
            "No valid data from barometer 0",
            b"\x00",
            "Preflight Fail: No valid data from Baro 0",
        ),
    ),
    "battery": (CheckEvent("check_battery_missing", "Battery 1 missing", b"\x01"),),
    "rc": (CheckEvent("check_modes_manual_control", "No manual control input"),),
}


def check_events(checks: list[str]) -> list[CheckEvent]:
    """The events reporting ``checks``, each once, in order."""
    out: list[CheckEvent] = []
    for check in checks:
        for event in CHECK_EVENTS.get(check, ()):
            if event not in out:
                out.append(event)
    return out


class EventSender:
    """Sends one vehicle's EVENTs with their running sequence number."""

    def __init__(self, vehicle) -> None:
        self.v = vehicle
        self.sequence = 0

    def send(self, name: str, level: int, args: bytes = b"") -> None:
        v = self.v
        fields = (
            0,
            0,
            libevents.event_id(name),
            v.time_boot_ms,
            self.sequence,
            libevents.log_levels(level),
            args,
        )
        v.mav.send(libevents.event_message(mavlink, *fields))
        self.sequence = (self.sequence + 1) & 0xFFFF


class HealthReport:
    """Decides when PX4 reports its checks, and sends the report."""

    def __init__(self, events: EventSender, text) -> None:
        self.events = events
        self.text = text
        self.reported: tuple[str, ...] | None = None
        self.last_at = -math.inf

    def reset(self) -> None:
        """After a boot nothing was reported yet."""
        self.reported = None
        self.last_at = -math.inf

    def update(self, checks: list[str], now: float, force: bool = False) -> None:
        current = tuple(checks)
        if not force and (current == self.reported or now - self.last_at < MIN_REPORT_INTERVAL_S):
            return
        self.reported, self.last_at = current, now
        failing = check_events(checks)
        send = self.events.send
        send("commander_arming_check_summary", libevents.LEVEL_PROTOCOL, bytes(1 + 8 + 8 + 4 + 4))
        for event in failing:
            send(event.name, libevents.LEVEL_ERROR, struct.pack("<IB", ALL_MODES, 0) + event.args)
        send("commander_health_summary", libevents.LEVEL_PROTOCOL, bytes(1 + 8 + 8 + 8))
        for event in failing:
            if event.legacy_text is not None:
                self.text(event.legacy_text)
