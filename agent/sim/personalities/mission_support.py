"""What both firmwares share in hosting the mission protocol and running the mission.

:class:`MissionSupport` owns a vehicle's :class:`~agent.sim.mission_protocol.MissionProtocol` and
:class:`~agent.sim.mission_exec.MissionRunner` and answers for the personality; ``px4_mission.py``
and ``ardupilot_mission.py`` fill in what their firmware does differently (item 0 as home, which
items count as reached, what the end of a mission means, MISSION_CURRENT's fields).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import telemetry, wire
from agent.sim.mission_exec import ACTIVE, COMPLETE, ExecPolicy, MissionRunner
from agent.sim.mission_items import MISSION, MissionItem
from agent.sim.mission_protocol import MESSAGES, MissionProtocol, Profile

M = mavlink


class MissionSupport:
    """One vehicle's plans, transfers and mission progress, for its personality ``p``."""

    PROFILE: Profile
    POLICY: ExecPolicy
    FIRST_SEQ = 0

    def __init__(self, personality):
        self.p = personality
        self.v = personality.v
        self.protocol = MissionProtocol(self.v, self, self.PROFILE)
        self.runner = MissionRunner(self.v, self, self.POLICY, self.FIRST_SEQ)

    # --- called by the personality ------------------------------------------------------------
    def handles(self, mtype: str) -> bool:
        return mtype in MESSAGES

    def handle(self, msg) -> None:
        self.protocol.handle(msg)

    def boot(self) -> None:
        """After a reboot: transfers are gone, the stored mission is kept and starts over."""
        self.protocol.reset()
        self.runner.reset()

    def tick(self, in_mission_mode: bool) -> None:
        self.protocol.tick()
        if in_mission_mode:
            self.runner.tick()
        else:
            self.runner.pause()

    def enter(self) -> None:
        """The vehicle switched into its mission mode: resume the current item (or start over)."""
        self.runner.restart_if_complete()
        self.runner.pause()

    def has_mission(self) -> bool:
        return self.runner.has_items()

    # --- MissionHost --------------------------------------------------------------------------
    def text(self, severity: int, text: str) -> None:
        self.p.text(severity, text)

    def home_item(self) -> MissionItem:
        v = self.v
        lat, lon = v.home_position() if self.p.origin_set else (0.0, 0.0)
        return MissionItem(
            0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
            round(lat * 1e7), round(lon * 1e7), v.home_alt if self.p.origin_set else 0.0,
        )  # fmt: skip

    def plan_changed(self, plan_type: int) -> None:
        if plan_type == MISSION:
            self.runner.reset()

    def set_current(self, seq: int) -> bool:
        return self.runner.set_current(seq)

    def current_seq(self) -> int:
        return self.runner.seq

    def can_clear(self, plan_type: int) -> bool:
        return True

    def guided_item(self, item: MissionItem) -> int:
        return M.MAV_MISSION_UNSUPPORTED

    # --- RunnerHost ---------------------------------------------------------------------------
    def mission_items(self) -> list[MissionItem]:
        return self.protocol.plans[MISSION]

    # What each firmware decides for itself (px4_mission.py, ardupilot_mission.py).
    def acceptance_m(self, item: MissionItem) -> float:
        raise NotImplementedError

    def waypoint_yaw(self, item: MissionItem) -> float | None:
        raise NotImplementedError

    def takeoff_alt_amsl(self) -> float:
        raise NotImplementedError

    def mission_rtl(self) -> None:
        raise NotImplementedError

    def mission_finished(self, landed: bool) -> None:
        raise NotImplementedError

    def mission_takeoff(self, alt_amsl: float) -> None:
        self.v.start_takeoff(alt_amsl)

    def can_leave_ground(self) -> bool:
        return self.v.armed

    def home_changed(self) -> None:
        telemetry.send_home_position(self.v)

    def item_started(self, item: MissionItem) -> None: ...

    def item_reached(self, seq: int) -> None:
        self.v.mav.mission_item_reached_send(seq)

    def current_changed(self, seq: int) -> None:
        self.send_current()

    # --- MISSION_CURRENT ----------------------------------------------------------------------
    def mission_state(self, in_mission_mode: bool) -> int:
        """MISSION_STATE of the current mission."""
        if not self.has_mission():
            return M.MISSION_STATE_NO_MISSION
        state = self.runner.state
        if state == COMPLETE:
            return M.MISSION_STATE_COMPLETE
        if state == ACTIVE:
            return M.MISSION_STATE_ACTIVE if in_mission_mode else M.MISSION_STATE_PAUSED
        return M.MISSION_STATE_NOT_STARTED

    def current_fields(self) -> tuple[int, int, int, int]:
        """seq, total, mission_state, mission_mode as the firmware fills them."""
        raise NotImplementedError

    def send_periodic(self) -> None:
        """MISSION_CURRENT as its stream sends it."""
        self.send_current()

    def send_current(self) -> None:
        seq, total, state, mode = self.current_fields()
        msg = M.MAVLink_mission_current_message(seq, total, state, mode)
        if self.PROFILE.opaque_ids:
            ids = self.protocol.ids
            self.v.mav.send(wire.with_extensions(msg, "III", ids[MISSION], ids[1], ids[2]))
        else:
            self.v.mav.send(msg)
