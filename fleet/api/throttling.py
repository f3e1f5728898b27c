"""Rate limit of the command endpoint: per user (per client address when anonymous), rate from
``FLEETDECK_CMD_THROTTLE`` (``REST_FRAMEWORK["DEFAULT_THROTTLE_RATES"]["drone-commands"]``).

The window lives in Redis, next to the live drone state every web process already reads, so one
limit holds across all web processes. It is a sliding log like DRF's own throttle (no burst of
twice the rate across a window boundary), but checked and recorded in one script: DRF's
``SimpleRateThrottle`` reads the history and writes it back, two round trips on the command's hot
path, and two processes reading at once could both let a request through.
"""

from __future__ import annotations

import uuid
from typing import Any

from rest_framework.request import Request
from rest_framework.throttling import SimpleRateThrottle

from fleet.api.deps import get_fleet_client
from fleet.bridge import keys

COMMAND_SCOPE = "drone-commands"

# KEYS[1]: the user's log; ARGV: limit, window (ms), a member naming this request.
# Returns 0 when the request may go (and records it), else the ms until the oldest entry expires.
# Redis's own clock, so web processes on hosts with skewed clocks share one window.
_TAKE = """
local now_s, now_us = unpack(redis.call('TIME'))
local now = now_s * 1000 + math.floor(now_us / 1000)
local limit, window = tonumber(ARGV[1]), tonumber(ARGV[2])
redis.call('ZREMRANGEBYSCORE', KEYS[1], '-inf', now - window)
if redis.call('ZCARD', KEYS[1]) >= limit then
  local oldest = redis.call('ZRANGE', KEYS[1], 0, 0, 'WITHSCORES')
  return math.max(1, tonumber(oldest[2]) + window - now)
end
redis.call('ZADD', KEYS[1], now, ARGV[3])
redis.call('PEXPIRE', KEYS[1], window)
return 0
"""


class CommandRateThrottle(SimpleRateThrottle):
    """A scoped per-user throttle: the scope is fixed here rather than read from the view, so
    the read endpoints of the same viewset are never throttled by accident."""

    scope = COMMAND_SCOPE
    #: Set by SimpleRateThrottle.__init__ from the rate (the stubs do not declare them).
    num_requests: int
    duration: int

    def __init__(self) -> None:
        super().__init__()  # the rate, parsed (and refused by name at start-up: webapp/settings.py)
        self._wait_ms = 0

    def get_cache_key(self, request: Request, view: Any) -> str:
        user = request.user
        ident = f"user:{user.pk}" if user and user.is_authenticated else f"addr:{self.get_ident(request)}"
        return keys.throttle(ident)

    def allow_request(self, request: Request, view: Any) -> bool:
        if self.rate is None:
            return True
        limit, window_s = self.num_requests, self.duration
        self._wait_ms = int(
            get_fleet_client().redis.eval(
                _TAKE, 1, self.get_cache_key(request, view), limit, int(window_s * 1000), uuid.uuid4().hex
            )
        )
        return self._wait_ms == 0

    def wait(self) -> float | None:
        """Seconds until the user may command again (DRF sends it as ``Retry-After``)."""
        return self._wait_ms / 1000 if self._wait_ms else None
