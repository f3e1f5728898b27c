"""Flight-mode numbers of each autopilot and their MAVSDK-style names (telemetry ``flight_mode``).

PX4 packs its mode into HEARTBEAT.custom_mode as ``main << 16 | sub << 24`` (px4_custom_mode.h);
ArduPilot Copter uses plain numbers (its ``Mode::Number``). The names are
those MAVSDK reports, so the ground side sees the same vocabulary whatever flies.
"""

from __future__ import annotations

from dataclasses import dataclass

# --- PX4 -------------------------------------------------------------------------------------------
PX4_MAIN_MANUAL = 1
PX4_MAIN_ALTCTL = 2
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_ACRO = 5
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_STABILIZED = 7
PX4_MAIN_RATTITUDE = 8

PX4_AUTO_READY = 1
PX4_AUTO_TAKEOFF = 2
PX4_AUTO_LOITER = 3
PX4_AUTO_MISSION = 4
PX4_AUTO_RTL = 5
PX4_AUTO_LAND = 6
PX4_AUTO_FOLLOW_TARGET = 8
PX4_AUTO_PRECLAND = 9

_PX4_MAIN_NAMES = {
    PX4_MAIN_MANUAL: "manual",
    PX4_MAIN_ALTCTL: "altctl",
    PX4_MAIN_POSCTL: "posctl",
    PX4_MAIN_ACRO: "acro",
    PX4_MAIN_OFFBOARD: "offboard",
    PX4_MAIN_STABILIZED: "stabilized",
    PX4_MAIN_RATTITUDE: "rattitude",
}
_PX4_AUTO_NAMES = {
    PX4_AUTO_READY: "ready",
    PX4_AUTO_TAKEOFF: "takeoff",
    PX4_AUTO_LOITER: "hold",
    PX4_AUTO_MISSION: "mission",
    PX4_AUTO_RTL: "return_to_launch",
    PX4_AUTO_LAND: "land",
    PX4_AUTO_FOLLOW_TARGET: "follow_me",
    PX4_AUTO_PRECLAND: "land",
}
#: Modes in which the pilot's sticks fly the vehicle.
_PX4_MANUAL_MAINS = frozenset(
    {
        PX4_MAIN_MANUAL,
        PX4_MAIN_ALTCTL,
        PX4_MAIN_POSCTL,
        PX4_MAIN_ACRO,
        PX4_MAIN_STABILIZED,
        PX4_MAIN_RATTITUDE,
    }
)


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """The HEARTBEAT.custom_mode value of a PX4 main/sub mode."""
    return (main << 16) | (sub << 24)


def px4_split(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


@dataclass(frozen=True)
class ModeName:
    """A decoded mode: its MAVSDK name and whether the pilot's RC is flying."""

    name: str
    manual: bool


def px4_mode(custom_mode: int) -> ModeName:
    """Name a PX4 custom_mode."""
    main, sub = px4_split(custom_mode)
    if main == PX4_MAIN_AUTO:
        return ModeName(_PX4_AUTO_NAMES.get(sub, "unknown"), False)
    return ModeName(_PX4_MAIN_NAMES.get(main, "unknown"), main in _PX4_MANUAL_MAINS)


# --- ArduPilot Copter -------------------------------------------------------------------------------
COPTER_MODES = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "DRIFT": 11,
    "SPORT": 13,
    "FLIP": 14,
    "AUTOTUNE": 15,
    "POSHOLD": 16,
    "BRAKE": 17,
    "THROW": 18,
    "AVOID_ADSB": 19,
    "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
    "FLOWHOLD": 22,
    "FOLLOW": 23,
    "ZIGZAG": 24,
    "SYSTEMID": 25,
    "AUTOROTATE": 26,
    "AUTO_RTL": 27,
    "TURTLE": 28,
}
COPTER_MODE_NAMES = {number: name for name, number in COPTER_MODES.items()}
COPTER_GUIDED = COPTER_MODES["GUIDED"]
COPTER_RTL = COPTER_MODES["RTL"]
COPTER_LAND = COPTER_MODES["LAND"]
COPTER_BRAKE = COPTER_MODES["BRAKE"]

_COPTER_NAMES = {
    "RTL": "return_to_launch",
    "SMART_RTL": "return_to_launch",
    "AUTO_RTL": "return_to_launch",
    "LAND": "land",
    "AUTO": "mission",
    "LOITER": "posctl",
    "POSHOLD": "posctl",
    "ALT_HOLD": "altctl",
    "STABILIZE": "stabilized",
    "ACRO": "acro",
    "BRAKE": "hold",
    "FOLLOW": "follow_me",
}
_COPTER_MANUAL = frozenset(
    {"STABILIZE", "ACRO", "ALT_HOLD", "LOITER", "POSHOLD", "DRIFT", "SPORT", "FLOWHOLD"}
)


def copter_mode(custom_mode: int, *, offboard: bool = False, taking_off: bool = False) -> ModeName:
    """Name an ArduCopter mode. GUIDED is where the agent flies everything, so its name comes from
    what the agent is doing there: streaming setpoints (offboard), climbing (takeoff), else hold."""
    label = COPTER_MODE_NAMES.get(custom_mode, "")
    if label == "GUIDED":
        if offboard:
            return ModeName("offboard", False)
        return ModeName("takeoff" if taking_off else "hold", False)
    return ModeName(_COPTER_NAMES.get(label, "unknown"), label in _COPTER_MANUAL)
