"""Forgetting a drone through the API (admins): the rules are the domain's
(``fleet.domain.admission.check_forgettable``), applied by the bridge; this maps what only an HTTP
client needs to know, the bridge being down or not answering, to 503."""

from __future__ import annotations

from fleet.api.exceptions import BridgeUnavailable
from fleet.client import BridgeNotRunning, BridgeTimeout, FleetClient
from fleet.domain.events import CommandSource


class BridgeNotAnswering(BridgeUnavailable):
    default_code = "bridge_not_answering"
    default_detail = "the fleet bridge did not answer in time; the drone may or may not be forgotten"


def forget_drone(client: FleetClient, drone_id: str, source: CommandSource) -> None:
    """Raises DroneNotFound (404), DroneNotForgettable (409), BridgeUnavailable (503)."""
    try:
        client.forget_drone(drone_id, source)
    except BridgeNotRunning:
        raise BridgeUnavailable() from None
    except BridgeTimeout:
        raise BridgeNotAnswering() from None
