"""Rate limit of the command endpoint: per user (per client address when anonymous), rate from
``FLEETDECK_CMD_THROTTLE`` (``REST_FRAMEWORK["DEFAULT_THROTTLE_RATES"]["drone-commands"]``).

The history lives in Django's default cache: per process with the default local-memory cache, so
a deployment with several web processes configures a shared cache (Redis) for one limit across them.
"""

from __future__ import annotations

from rest_framework.throttling import UserRateThrottle

COMMAND_SCOPE = "drone-commands"


class CommandRateThrottle(UserRateThrottle):
    """A scoped per-user throttle: the scope is fixed here rather than read from the view, so
    the read endpoints of the same viewset are never throttled by accident."""

    scope = COMMAND_SCOPE
