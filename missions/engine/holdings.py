"""The drones one mission holds, by handle: the only names the sandbox can use for a drone.

The supervisor gives the sandbox a handle (1, 2, …) for each drone it assigns and resolves every
request through :meth:`Holdings.resolve`, so a request can only ever reach a drone this mission holds
now: a made-up handle is unknown, a revoked one is ``revoked``, and after a replacement the same
handle names the replacement. Thread-safe.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass

from missions.engine.causes import Cause
from missions.engine.errors import MissionAbort


@dataclass
class Slot:
    handle: int
    drone_id: str
    #: The requirement the drone was assigned by: ``id``, ``sensors``, ``near`` or ``any``.
    kind: str
    sensors: tuple[str, ...] = ()
    revoked: bool = False

    @property
    def replaceable(self) -> bool:
        """A drone asked for by id or by sensors is the one the mission needs: no substitute."""
        return self.kind in ("near", "any")


class Holdings:
    def __init__(self, on_change: Callable[[list[str], list[str]], None]):
        self._lock = threading.Lock()
        self._slots: dict[int, Slot] = {}
        self._handles = itertools.count(1)
        self._used: list[str] = []
        self._on_change = on_change

    def add(self, drone_id: str, kind: str, sensors: tuple[str, ...] = ()) -> Slot:
        with self._lock:
            slot = Slot(next(self._handles), drone_id, kind, sensors)
            self._slots[slot.handle] = slot
            if drone_id not in self._used:
                self._used.append(drone_id)
        self._changed()
        return slot

    def slot(self, handle: object) -> Slot:
        """The live slot of ``handle``; ``revoked`` if the mission gave it up, ``security`` if it
        never existed (only a sandbox that escaped its code can send a handle it was never given)."""
        with self._lock:
            slot = self._slots.get(handle) if type(handle) is int else None
        if slot is None:
            raise MissionAbort(
                Cause.SECURITY, f"the sandbox asked about a drone this mission never held ({handle!r})"
            )
        if slot.revoked:
            raise MissionAbort(
                Cause.REVOKED, f"{slot.drone_id} was revoked from the mission and cannot be used"
            )
        return slot

    def resolve(self, handle: object) -> str:
        return self.slot(handle).drone_id

    def revoke(self, handle: int) -> str:
        with self._lock:
            slot = self._slots[handle]
            slot.revoked = True
        self._changed()
        return slot.drone_id

    def swap(self, handle: int, new_id: str) -> str:
        """The handle now names ``new_id`` (a replacement); returns the drone it named before."""
        with self._lock:
            slot = self._slots[handle]
            old, slot.drone_id = slot.drone_id, new_id
            if new_id not in self._used:
                self._used.append(new_id)
        self._changed()
        return old

    def holds(self, drone_id: str) -> Slot | None:
        with self._lock:
            return next((s for s in self._slots.values() if s.drone_id == drone_id and not s.revoked), None)

    def active(self) -> list[str]:
        with self._lock:
            return [s.drone_id for s in self._slots.values() if not s.revoked]

    def used(self) -> list[str]:
        with self._lock:
            return list(self._used)

    def release_all(self) -> list[str]:
        """Mark every drone given up (the mission ended); returns the ones that were held."""
        with self._lock:
            held = [s.drone_id for s in self._slots.values() if not s.revoked]
            for slot in self._slots.values():
                slot.revoked = True
        self._changed()
        return held

    def _changed(self) -> None:
        self._on_change(self.active(), self.used())
