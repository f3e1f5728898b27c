"""What a failed or cancelled mission leaves its drones doing: its ``on_end`` action, then free.

``hold`` hovers where it is, ``return`` flies home, ``land`` lands where it is. It applies to drones
in the air; a drone still armed on the ground is disarmed (nothing to hold or land there, and
disarmed is its safe state); a disarmed one on the ground is left alone. A drone the ground refuses
the action for its errors (critical battery, failed health check) is sent home instead, the one
command it accepts then; a drone a pilot flies by hand is left to the pilot. The actions go out to every
drone at once, each acknowledged (its command started) or reported as not done in the mission log;
nothing here raises: the drones are released whatever happened. Nothing is sent while the fleet
bridge is down: a command queued for it would fly whenever it next starts, into whatever the drone
does by then.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from fleet.client import FleetClient
from fleet.domain.drone import is_airborne
from fleet.domain.errors import DroneInErrorState, DroneInManualMode
from fleet.domain.events import CommandSource
from missions.engine.errors import FLEET_ERRORS

ACTIONS: dict[str, dict[str, str]] = {
    "hold": {"mode": "custom", "cmd": "cancel"},
    "return": {"mode": "action", "cmd": "return"},
    "land": {"mode": "action", "cmd": "land"},
}
DISARM = {"mode": "action", "cmd": "disarm"}
#: How long each drone has to acknowledge its action.
ACK_TIMEOUT_S = 5.0


def apply_on_end(
    action: str, drone_ids: list[str], fleet: FleetClient, mission_id: str, note: Callable[[str], None]
) -> None:
    """Send ``action`` to every drone of ``drone_ids`` that needs one, in parallel; ``note`` gets a
    line for each drone (what it was told, and whether it acknowledged)."""
    source = CommandSource.mission(mission_id)

    def one(drone_id: str) -> None:
        try:
            view = fleet.drone(drone_id)
            telemetry = view.telemetry if view else None
            if is_airborne(telemetry):
                body = ACTIONS[action]
            elif telemetry and telemetry.get("armed"):
                body = DISARM
            else:
                note(f"on_end: {drone_id} is on the ground, disarmed; nothing to do")
                return
            what = "disarm" if body is DISARM else action
            try:
                _, status = fleet.send_and_wait(
                    drone_id, body, source, "start", ACK_TIMEOUT_S, require_bridge=True
                )
            except DroneInErrorState:
                # Refused for its errors (critical battery, failed health check): only a return is
                # accepted then, and a drone with such errors is safest on its way home.
                what, body = "return", ACTIONS["return"]
                _, status = fleet.send_and_wait(
                    drone_id, body, source, "start", ACK_TIMEOUT_S, require_bridge=True
                )
        except DroneInManualMode:
            note(f"on_end: {drone_id} is flown by a pilot; it is left to the pilot")
            return
        except FLEET_ERRORS as exc:
            note(f"on_end: could not send {action} to {drone_id}: {exc}")
            return
        if status is None:
            note(f"on_end: {drone_id} did not acknowledge {what} within {ACK_TIMEOUT_S:g} s")
        elif status["state"] == "failure":
            note(f"on_end: {drone_id} refused {what}: {status.get('reason')}")
        else:
            note(f"on_end: {drone_id} told to {what}")

    threads = [threading.Thread(target=one, args=(d,), name=f"on_end-{d}", daemon=True) for d in drone_ids]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(ACK_TIMEOUT_S + 5)
