"""How the API reaches the drones: the one function that hands out the fleet client.

Views never build a client themselves, so the whole API reads and commands the fleet through the
same object a Celery mission worker uses, and tests point it at their own Redis by setting
``settings.REDIS_URL``. One client per Redis URL, kept for the process: it holds the connection pool.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from django.conf import settings

if TYPE_CHECKING:
    from fleet.client import FleetClient

_clients: dict[str, FleetClient] = {}
_lock = threading.Lock()


def get_fleet_client() -> FleetClient:
    """The process's fleet client for ``settings.REDIS_URL``."""
    from fleet.client import FleetClient  # imported when first used: URL loading stays light

    url = settings.REDIS_URL
    client = _clients.get(url)
    if client is None:
        with _lock:
            client = _clients.setdefault(url, FleetClient(url))
    return client
