"""The MAVLink mission microservice on the vehicle side: upload, download, clear, set current.

Upload: the client sends MISSION_COUNT, the vehicle requests each item in turn and answers the last
one with MISSION_ACK; download: MISSION_REQUEST_LIST, MISSION_COUNT, then the client requests each
item; an upload of 0 items or MISSION_CLEAR_ALL clears a plan. One transfer runs at a time; the
vehicle re-requests an item it has not received after the retry interval and abandons a transfer
whose client has gone quiet for the protocol timeout. Times are simulated seconds, as a SITL
firmware's timers are. Mission, geofence and rally plans are kept apart (``mission_type``).

The firmwares differ (:class:`Profile`), and clients depend on the differences:

- **PX4** (``mavlink_mission.cpp``): re-requests after 250 ms, gives up after 5 s ("Operation
  timeout"); requests with MISSION_REQUEST_INT unless the client speaks the legacy float messages;
  a download must start with MISSION_REQUEST_LIST; a new plan replaces the old one only once every
  item arrived; MISSION_ACK and MISSION_COUNT carry a CRC32 of the plan as ``opaque_id``.
- **ArduPilot** (``MissionItemProtocol.cpp``): item 0 is home (replaced by the vehicle's own home on
  upload, its home on download); requests with the legacy MISSION_REQUEST every second and cancels
  after 8 s (MISSION_ACK OPERATION_CANCELLED); answers any item request without a listing first;
  warns once per boot about the legacy float messages; "Flight plan received" on completion; a
  mission item with ``current`` 2 is a guided goto and 3 an altitude change, not a plan item.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import wire
from agent.sim.mission_items import (
    ALL,
    FLOAT_FRAME,
    INT_FRAME,
    MISSION,
    PLAN_TYPES,
    MissionItem,
    ardupilot_check,
    plan_crc32,
    px4_check,
)

M = mavlink
ACCEPTED = M.MAV_MISSION_ACCEPTED
INFO, WARNING, CRITICAL = M.MAV_SEVERITY_INFO, M.MAV_SEVERITY_WARNING, M.MAV_SEVERITY_CRITICAL
MESSAGES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_ACK",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
    }
)


@dataclass(frozen=True)
class Profile:
    """How one firmware runs the protocol."""

    #: Item 0 is home: not part of the plan, filled from the vehicle's home on download.
    home_at_zero: bool
    #: Items are requested with the legacy MISSION_REQUEST (else as the client last spoke).
    request_legacy: bool
    retry_s: float
    timeout_s: float
    max_items: int
    #: MISSION_ACK / MISSION_COUNT / MISSION_CURRENT carry the plan's opaque id.
    opaque_ids: bool
    check: Callable[[MissionItem, int], int]
    #: Downloaded global items use the integer frame variants in MISSION_ITEM_INT.
    int_frames_out: bool


PX4 = Profile(False, False, 0.25, 5.0, 2000, True, px4_check, True)
ARDUPILOT = Profile(True, True, 1.0, 8.0, 724, False, ardupilot_check, False)


class MissionHost(Protocol):
    """What the protocol needs from the personality that runs it."""

    def text(self, severity: int, text: str) -> None: ...

    def home_item(self) -> MissionItem: ...

    def plan_changed(self, plan_type: int) -> None: ...

    def set_current(self, seq: int) -> bool: ...

    def current_seq(self) -> int: ...

    def can_clear(self, plan_type: int) -> bool: ...

    def guided_item(self, item: MissionItem) -> int: ...


class _Transfer:
    """An upload (items arrive) or a download (items leave) in progress."""

    __slots__ = ("count", "items", "last_recv", "last_sent", "partner", "plan_type", "seq", "upload")

    def __init__(self, upload: bool, partner: tuple[int, int], plan_type: int, count: int, now: float):
        self.upload = upload
        self.partner = partner
        self.plan_type = plan_type
        self.count = count
        self.seq = 0
        self.items: list[MissionItem] = []
        self.last_recv = now
        self.last_sent = now


class MissionProtocol:
    """One vehicle's stored plans and the transfer state machine."""

    def __init__(self, vehicle, host: MissionHost, profile: Profile):
        self.v = vehicle
        self.host = host
        self.profile = profile
        self.plans: dict[int, list[MissionItem]] = {t: [] for t in PLAN_TYPES}
        self.ids: dict[int, int] = dict.fromkeys(PLAN_TYPES, 0)
        self.transfer: _Transfer | None = None
        #: The client spoke MISSION_ITEM_INT / MISSION_REQUEST_INT last (PX4 answers in kind).
        self.int_mode = True
        #: A finished upload, remembered so a repeated last item is acknowledged again (PX4).
        self._last_upload: tuple[tuple[int, int], int, int] | None = None
        self.reset()

    def reset(self) -> None:
        """After a boot: no transfer, warnings not sent yet; the stored plans survive."""
        self.transfer = None
        self._warned: set[str] = set()

    # --- plan access --------------------------------------------------------------------------
    def offset(self, plan_type: int) -> int:
        return 1 if self.profile.home_at_zero and plan_type == MISSION else 0

    def count(self, plan_type: int) -> int:
        return len(self.plans[plan_type]) + self.offset(plan_type)

    def item(self, plan_type: int, seq: int) -> MissionItem | None:
        off = self.offset(plan_type)
        if off and seq == 0:
            return self.host.home_item()
        index = seq - off
        items = self.plans[plan_type]
        return items[index] if 0 <= index < len(items) else None

    # --- messages -----------------------------------------------------------------------------
    def handle(self, msg) -> None:
        """One MISSION_* message addressed to this vehicle (the caller checked ``MESSAGES``)."""
        if msg.target_system not in (0, self.v.sysid):
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.get_type()
        plan_type = getattr(msg, "mission_type", MISSION)
        if mtype == "MISSION_COUNT":
            self._count(msg.count, plan_type, src)
        elif mtype in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            self._item(msg, src)
        elif mtype == "MISSION_REQUEST_LIST":
            self._request_list(plan_type, src)
        elif mtype in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            self._request(msg.seq, plan_type, mtype == "MISSION_REQUEST_INT", src)
        elif mtype == "MISSION_ACK":
            t = self.transfer
            if t is not None and not t.upload and t.partner == src and t.plan_type == plan_type:
                self.transfer = None  # the client confirms the download
        elif mtype == "MISSION_CLEAR_ALL":
            self._clear_all(plan_type, src)
        elif mtype == "MISSION_SET_CURRENT":
            self._set_current(msg.seq)

    def tick(self) -> None:
        """Re-request a missing item; abandon a transfer whose client went quiet."""
        t = self.transfer
        if t is None:
            return
        now = self.v.now
        if now - t.last_recv > self.profile.timeout_s:
            self.transfer = None
            if self.profile.home_at_zero:
                if t.upload:
                    self._ack(t.partner, M.MAV_MISSION_OPERATION_CANCELLED, t.plan_type)
                    self.host.text(WARNING, "Mission upload timeout")
            else:
                self.host.text(CRITICAL, "Operation timeout")
        elif t.upload and now - t.last_sent > self.profile.retry_s:
            self._send_request(t)

    # --- upload -------------------------------------------------------------------------------
    def _count(self, count: int, plan_type: int, src: tuple[int, int]) -> None:
        p, t = self.profile, self.transfer
        if plan_type not in PLAN_TYPES:
            self._ack(src, M.MAV_MISSION_UNSUPPORTED, plan_type)
            return
        if t is not None:
            if t.partner != src or not t.upload:
                self._busy(src, plan_type, "WPM: IGN MISSION_COUNT: Busy")
                return
            if not p.home_at_zero and t.seq > 0:
                self._busy(src, plan_type, "WPM: REJ. CMD: Busy")
                return
            # The vehicle's first request was lost (PX4), or the client restarts (ArduPilot).
        if count > p.max_items:
            self._ack(src, M.MAV_MISSION_NO_SPACE, plan_type)
            if p.home_at_zero:
                self.host.text(WARNING, f"Only {p.max_items} items are supported")
            return
        if count - self.offset(plan_type) <= 0:
            self.transfer = None
            self._commit(plan_type, [])
            self._ack(src, ACCEPTED, plan_type, self.ids[plan_type])
            return
        self.transfer = _Transfer(True, src, plan_type, count, self.v.now)
        self._send_request(self.transfer)

    def _send_request(self, t: _Transfer) -> None:
        t.last_sent = self.v.now
        if self.profile.request_legacy or not self.int_mode:
            self.v.mav.mission_request_send(*t.partner, t.seq, t.plan_type)
        else:
            self.v.mav.mission_request_int_send(*t.partner, t.seq, t.plan_type)

    def _item(self, msg, src: tuple[int, int]) -> None:
        p = self.profile
        item = MissionItem.from_message(msg)
        legacy = msg.get_type() == "MISSION_ITEM"
        if p.home_at_zero and item.mission_type == MISSION and item.current in (2, 3):
            self._ack(src, self.host.guided_item(item), MISSION)
            return
        if p.home_at_zero and legacy:
            self._warn_once("got MISSION_ITEM; GCS should send MISSION_ITEM_INT")
        if not p.home_at_zero:
            self.int_mode = not legacy
        t = self.transfer
        if t is None or not t.upload:
            last = self._last_upload
            if not p.home_at_zero and last == (src, item.mission_type, item.seq):
                self._ack(src, ACCEPTED, item.mission_type, self.ids[item.mission_type])
                return
            if not p.home_at_zero:
                self.host.text(CRITICAL, "IGN MISSION_ITEM: No transfer")
            self._ack(src, M.MAV_MISSION_ERROR, item.mission_type)
            return
        if t.partner != src:
            if p.home_at_zero:
                self._ack(src, M.MAV_MISSION_DENIED, item.mission_type)
            else:
                self.host.text(CRITICAL, "REJ. MIS ITEM: partner id mismatch")
            return
        if item.mission_type != t.plan_type:
            self._ack(src, M.MAV_MISSION_ERROR, item.mission_type)
            return
        t.last_recv = self.v.now
        if item.seq != t.seq:
            if p.home_at_zero:
                self._ack(src, M.MAV_MISSION_INVALID_SEQUENCE, t.plan_type)
            return  # PX4 ignores it and asks again
        result = ACCEPTED if (p.home_at_zero and item.seq == 0) else p.check(item, t.plan_type)
        if result != ACCEPTED:
            self.transfer = None
            if not p.home_at_zero:
                self.host.text(CRITICAL, "IGN MISSION_ITEM: Invalid item")
            self._ack(src, result, t.plan_type)
            return
        t.items.append(item)
        t.seq += 1
        if t.seq < t.count:
            self._send_request(t)
            return
        self.transfer = None
        off = self.offset(t.plan_type)
        self._commit(t.plan_type, t.items[off:])
        self._last_upload = (src, t.plan_type, t.count - 1)
        if p.home_at_zero and t.plan_type == MISSION:
            self.host.text(INFO, "Flight plan received")
        self._ack(src, ACCEPTED, t.plan_type, self.ids[t.plan_type])

    def _commit(self, plan_type: int, items: list[MissionItem]) -> None:
        self.plans[plan_type] = items
        self.ids[plan_type] = plan_crc32(items) if self.profile.opaque_ids else 0
        self.host.plan_changed(plan_type)

    # --- download -----------------------------------------------------------------------------
    def _request_list(self, plan_type: int, src: tuple[int, int]) -> None:
        t = self.transfer
        if plan_type not in PLAN_TYPES:
            self._ack(src, M.MAV_MISSION_UNSUPPORTED, plan_type)
            return
        if t is not None and t.upload:
            if self.profile.home_at_zero:
                self._ack(src, M.MAV_MISSION_DENIED, plan_type)
            else:
                self.host.text(INFO, "Mission download request ignored, already active")
            return
        count = self.count(plan_type)
        if not self.profile.home_at_zero:
            self.transfer = _Transfer(False, src, plan_type, count, self.v.now)
        msg = M.MAVLink_mission_count_message(src[0], src[1], count, plan_type)
        if self.profile.opaque_ids:
            self.v.mav.send(wire.with_extensions(msg, "I", self.ids[plan_type]))
        else:
            self.v.mav.send(msg)

    def _request(self, seq: int, plan_type: int, as_int: bool, src: tuple[int, int]) -> None:
        p, t = self.profile, self.transfer
        if p.home_at_zero:
            if t is not None and t.upload:
                self._ack(src, M.MAV_MISSION_DENIED, plan_type)
                return
            if not as_int:
                self._warn_once("got MISSION_REQUEST; use MISSION_REQUEST_INT!")
        else:
            self.int_mode = as_int
            if t is None or t.upload or t.partner != src or t.plan_type != plan_type:
                if t is not None and t.partner != src:
                    self.host.text(CRITICAL, "WPM: REJ. CMD: partner id mismatch")
                return  # no listing from this client: ignored
            t.last_recv = self.v.now
            if seq == t.seq and seq < t.count:
                t.seq += 1
            elif seq != t.seq - 1:
                self.transfer = None
                self.host.text(CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
                self._ack(src, M.MAV_MISSION_ERROR, plan_type)
                return
        item = self.item(plan_type, seq) if plan_type in PLAN_TYPES else None
        if item is None:
            if not p.home_at_zero:
                self.transfer = None
            self._ack(src, M.MAV_MISSION_INVALID_SEQUENCE, plan_type)
            return
        current = 1 if plan_type == MISSION and seq == self.host.current_seq() else 0
        out = item.with_seq(seq, current)
        if as_int and p.int_frames_out:
            frame = INT_FRAME.get(out.frame, out.frame)
        else:
            frame = FLOAT_FRAME.get(out.frame, out.frame)
        out.send(self.v.mav, src, as_int, frame)

    # --- clear and current --------------------------------------------------------------------
    def _clear_all(self, plan_type: int, src: tuple[int, int]) -> None:
        types = PLAN_TYPES if plan_type == ALL else (plan_type,)
        if plan_type != ALL and plan_type not in PLAN_TYPES:
            self._ack(src, M.MAV_MISSION_UNSUPPORTED, plan_type)
            return
        if self.transfer is not None:
            if self.profile.home_at_zero:
                self._ack(src, M.MAV_MISSION_ERROR, plan_type)
            else:
                self.host.text(CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return
        if not all(self.host.can_clear(t) for t in types):
            self._ack(src, M.MAV_MISSION_ERROR, plan_type)
            return
        for t in types:
            self._commit(t, [])
        self._ack(src, ACCEPTED, plan_type)

    def _set_current(self, seq: int) -> None:
        if self.transfer is not None and self.transfer.upload:
            if not self.profile.home_at_zero:
                self.host.text(CRITICAL, "WPM: IGN WP CURR CMD: Busy")
            return
        if not self.host.set_current(seq) and not self.profile.home_at_zero:
            self.host.text(CRITICAL, "WPM: WP CURR CMD: Not in list")

    # --- helpers ------------------------------------------------------------------------------
    def _ack(self, target: tuple[int, int], result: int, plan_type: int, opaque_id: int = 0) -> None:
        msg = M.MAVLink_mission_ack_message(target[0], target[1], result, plan_type)
        if self.profile.opaque_ids:
            self.v.mav.send(wire.with_extensions(msg, "I", opaque_id))
        else:
            self.v.mav.send(msg)

    def _busy(self, src: tuple[int, int], plan_type: int, text: str) -> None:
        if self.profile.home_at_zero:
            self._ack(src, M.MAV_MISSION_DENIED, plan_type)
        else:
            self.host.text(CRITICAL, text)
            self._ack(src, M.MAV_MISSION_ERROR, plan_type)

    def _warn_once(self, text: str) -> None:
        if text not in self._warned:
            self._warned.add(text)
            self.host.text(WARNING, text)
