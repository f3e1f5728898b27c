"""MAVLink side of the drone agent: link, state decoding and the PX4 / ArduPilot drivers.

``open_flight_controller(url, **options)`` (in :mod:`agent.mavlink.factory`) is the entry point;
importing this package stays cheap (pymavlink loads only when the factory is used).
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    if name == "open_flight_controller":
        from agent.mavlink.factory import open_flight_controller

        return open_flight_controller
    raise AttributeError(name)
