"""Rate limit of the command endpoint: per user (per client address when anonymous), rate from
``FLEETDECK_CMD_THROTTLE`` (``REST_FRAMEWORK["DEFAULT_THROTTLE_RATES"]["drone-commands"]``).

The history lives in Django's default cache: per process with the default local-memory cache, so
a deployment with several web processes configures a shared cache (Redis) for one limit across them.
"""

from __future__ import annotations

from functools import cache

from django.core.cache import BaseCache, caches
from django.core.signals import setting_changed
from rest_framework.throttling import UserRateThrottle

COMMAND_SCOPE = "drone-commands"


@cache
def _history() -> BaseCache:
    """One cache object for the process. Django hands out a new cache object per request under
    ASGI (caches are per async context), and with Redis that is a new connection per command."""
    return caches.create_connection("default")


def _forget_history(setting: str, **_: object) -> None:
    if setting == "CACHES":  # tests swap the cache backend
        _history.cache_clear()


setting_changed.connect(_forget_history)


class CommandRateThrottle(UserRateThrottle):
    """A scoped per-user throttle: the scope is fixed here rather than read from the view, so
    the read endpoints of the same viewset are never throttled by accident."""

    scope = COMMAND_SCOPE

    def __init__(self) -> None:
        self.cache = _history()
        super().__init__()
