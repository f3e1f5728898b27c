"""Mission items as the vehicle stores them, and which ones each firmware accepts on upload.

An item keeps MISSION_ITEM_INT's fields: ``x``/``y`` are degrees * 1e7 in global frames and plain
integers otherwise (MAV_FRAME_MISSION). A legacy MISSION_ITEM (float) is converted on arrival and
back on the way out, as both firmwares do. Acceptance follows the firmware's upload checks: PX4's
``parse_mavlink_mission_item`` (a fixed list of commands per frame, else UNSUPPORTED or
UNSUPPORTED_FRAME) and ArduPilot's ``mavlink_int_to_mission_cmd`` (most commands, a valid latitude
and longitude for those with a location).
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
MISSION, FENCE, RALLY, ALL = (
    M.MAV_MISSION_TYPE_MISSION,
    M.MAV_MISSION_TYPE_FENCE,
    M.MAV_MISSION_TYPE_RALLY,
    M.MAV_MISSION_TYPE_ALL,
)
PLAN_TYPES = (MISSION, FENCE, RALLY)
#: Global frames and their integer twins.
INT_FRAME = {
    M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
FLOAT_FRAME = {v: k for k, v in INT_FRAME.items()}
GLOBAL_FRAMES = frozenset(INT_FRAME) | frozenset(FLOAT_FRAME)
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})

C = M  # command constants, for the tables below
FENCE_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_RETURN_POINT,
    }
)
#: PX4: commands accepted with a global frame.
PX4_POSITION_COMMANDS = (
    frozenset(
        {
            C.MAV_CMD_NAV_WAYPOINT,
            C.MAV_CMD_NAV_LOITER_UNLIM,
            C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LAND,
            C.MAV_CMD_NAV_TAKEOFF,
            C.MAV_CMD_NAV_LOITER_TO_ALT,
            C.MAV_CMD_NAV_ROI,
            C.MAV_CMD_DO_SET_ROI,
            C.MAV_CMD_DO_SET_ROI_LOCATION,
            C.MAV_CMD_NAV_VTOL_TAKEOFF,
            C.MAV_CMD_NAV_VTOL_LAND,
            C.MAV_CMD_CONDITION_GATE,
            C.MAV_CMD_NAV_RALLY_POINT,
        }
    )
    | FENCE_COMMANDS
)
#: PX4: commands accepted with MAV_FRAME_MISSION (no position).
PX4_MISSION_FRAME_COMMANDS = frozenset(
    {
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_NAV_ROI,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_WINCH,
        C.MAV_CMD_DO_GRIPPER,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_DO_TRIGGER_CONTROL,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_MOUNT_CONFIGURE,
        C.MAV_CMD_DO_MOUNT_CONTROL,
        C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        C.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        C.MAV_CMD_SET_CAMERA_FOCUS,
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_IMAGE_STOP_CAPTURE,
        C.MAV_CMD_VIDEO_START_CAPTURE,
        C.MAV_CMD_VIDEO_STOP_CAPTURE,
        C.MAV_CMD_DO_CONTROL_VIDEO,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        C.MAV_CMD_OBLIQUE_SURVEY,
        C.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        C.MAV_CMD_SET_CAMERA_MODE,
        C.MAV_CMD_DO_VTOL_TRANSITION,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        C.MAV_CMD_DO_SET_ROI_NONE,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_DISTANCE,
        C.MAV_CMD_DO_SET_ACTUATOR,
    }
)
#: ArduPilot: commands that carry a location (latitude/longitude checked on upload).
ARDUPILOT_LOCATION_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TURNS,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LOITER_TO_ALT,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_PAYLOAD_PLACE,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
    }
)
#: ArduPilot: other commands it stores (run or skipped in flight, as the vehicle supports them).
ARDUPILOT_OTHER_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_GUIDED_ENABLE,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_DISTANCE,
        C.MAV_CMD_CONDITION_YAW,
        C.MAV_CMD_DO_SET_MODE,
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_DO_REPEAT_RELAY,
        C.MAV_CMD_DO_SET_SERVO,
        C.MAV_CMD_DO_REPEAT_SERVO,
        C.MAV_CMD_DO_SET_ROI_NONE,
        C.MAV_CMD_DO_DIGICAM_CONFIGURE,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_MOUNT_CONTROL,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        C.MAV_CMD_DO_FENCE_ENABLE,
        C.MAV_CMD_DO_PARACHUTE,
        C.MAV_CMD_DO_GRIPPER,
        C.MAV_CMD_DO_GUIDED_LIMITS,
        C.MAV_CMD_DO_WINCH,
        C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_IMAGE_STOP_CAPTURE,
        C.MAV_CMD_VIDEO_START_CAPTURE,
        C.MAV_CMD_VIDEO_STOP_CAPTURE,
        C.MAV_CMD_DO_SPRAYER,
        C.MAV_CMD_DO_AUX_FUNCTION,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One stored plan item (MISSION_ITEM_INT's fields)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    @classmethod
    def from_message(cls, msg) -> MissionItem:
        """From a MISSION_ITEM_INT or a legacy MISSION_ITEM (float position, degrees)."""
        x, y, frame = msg.x, msg.y, msg.frame
        if msg.get_type() == "MISSION_ITEM":
            if frame in GLOBAL_FRAMES:
                x, y = _e7(x), _e7(y)
            else:
                x, y = _int(x), _int(y)
        return cls(
            msg.seq, frame, msg.command, msg.current, msg.autocontinue,
            msg.param1, msg.param2, msg.param3, msg.param4, int(x), int(y), msg.z,
            getattr(msg, "mission_type", MISSION),
        )  # fmt: skip

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def lat(self) -> float:
        return self.x / 1e7

    @property
    def lon(self) -> float:
        return self.y / 1e7

    @property
    def has_position(self) -> bool:
        """A global item with a latitude and longitude (both zero means "here")."""
        return self.is_global and not (self.x == 0 and self.y == 0)

    @property
    def relative_alt(self) -> bool:
        return self.frame in RELATIVE_FRAMES

    def with_seq(self, seq: int, current: int = 0) -> MissionItem:
        return replace(self, seq=seq, current=current)

    def send(self, mav, target: tuple[int, int], as_int: bool, frame: int | None = None) -> None:
        """Send as MISSION_ITEM_INT (``as_int``) or the legacy float MISSION_ITEM."""
        frame = self.frame if frame is None else frame
        args = (self.param1, self.param2, self.param3, self.param4)
        if as_int:
            mav.mission_item_int_send(
                *target, self.seq, frame, self.command, self.current, self.autocontinue, *args,
                self.x, self.y, self.z, self.mission_type,
            )  # fmt: skip
            return
        x, y = (self.lat, self.lon) if self.is_global else (float(self.x), float(self.y))
        mav.mission_item_send(
            *target, self.seq, frame, self.command, self.current, self.autocontinue, *args,
            x, y, self.z, self.mission_type,
        )  # fmt: skip


def _e7(value: float) -> int:
    return round(value * 1e7) if math.isfinite(value) else 0


def _int(value: float) -> int:
    return round(value) if math.isfinite(value) else 0


def px4_check(item: MissionItem, plan_type: int) -> int:
    """PX4's MAV_MISSION_RESULT for an uploaded item."""
    if item.frame in GLOBAL_FRAMES:
        if item.command not in PX4_POSITION_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED
    elif item.frame == M.MAV_FRAME_MISSION:
        if item.command not in PX4_MISSION_FRAME_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED
    else:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    # A fence or rally item in a mission (or the reverse) is refused as an error.
    if plan_type == MISSION and (item.command in FENCE_COMMANDS or item.command == C.MAV_CMD_NAV_RALLY_POINT):
        return M.MAV_MISSION_ERROR
    return M.MAV_MISSION_ACCEPTED


def ardupilot_check(item: MissionItem, plan_type: int) -> int:
    """ArduPilot's MAV_MISSION_RESULT for an uploaded item."""
    if plan_type == FENCE:
        return M.MAV_MISSION_ACCEPTED if item.command in FENCE_COMMANDS else M.MAV_MISSION_UNSUPPORTED
    if plan_type == RALLY:
        ok = item.command == C.MAV_CMD_NAV_RALLY_POINT
        return M.MAV_MISSION_ACCEPTED if ok else M.MAV_MISSION_UNSUPPORTED
    if item.command in ARDUPILOT_LOCATION_COMMANDS:
        if item.frame not in GLOBAL_FRAMES and item.frame != M.MAV_FRAME_MISSION:
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        if item.is_global and not -90e7 <= item.x <= 90e7:
            return M.MAV_MISSION_INVALID_PARAM5_X
        if item.is_global and not -180e7 <= item.y <= 180e7:
            return M.MAV_MISSION_INVALID_PARAM6_Y
        return M.MAV_MISSION_ACCEPTED
    if item.command in ARDUPILOT_OTHER_COMMANDS:
        return M.MAV_MISSION_ACCEPTED
    return M.MAV_MISSION_UNSUPPORTED


def plan_crc32(items: list[MissionItem]) -> int:
    """An opaque plan id (PX4 keeps a CRC32 of the items): never 0 for a non-empty plan."""
    crc = 0
    for it in items:
        crc = zlib.crc32(
            struct.pack(
                "<BHBffffiif", it.frame, it.command, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
            ),
            crc,
        )  # fmt: skip
    return crc or (1 if items else 0)
