"""ROS 2 environment defaults for every process Fleetdeck starts (no Django, no rclpy import).

DDS discovery otherwise reaches the whole LAN: two laptops running the simulated fleet would
command each other's drones. Keeping discovery on this host is the safe default; a real
deployment that spans machines sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (e.g. ``SUBNET``) itself.
These must be in the environment before rclpy initialises, so entry points call
:func:`apply_defaults` first thing.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

DEFAULTS: dict[str, str] = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    # The only RMW shipped in requirements.txt; naming it avoids rmw_implementation's search.
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
}


def apply_defaults(environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Set each default that is not already set (an empty value counts as unset); returns the
    variables that were set so the caller can log them."""
    env = os.environ if environ is None else environ
    applied: dict[str, str] = {}
    for name, value in DEFAULTS.items():
        if not env.get(name):
            env[name] = value
            applied[name] = value
    return applied
