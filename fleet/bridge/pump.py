"""The command pump: BRPOPs what the fleet client queued and hands it to the ingest thread.

Commands (``fd:commands``) and mission requests (``fd:requests``) share the one blocking pop, so
neither waits behind the other's timeout; the ingest thread publishes and records them in order.
"""

from __future__ import annotations

import logging
import threading

import redis

from agent.protocol import ProtocolError, parse, schemas
from fleet.bridge import keys
from fleet.bridge.counters import Counters, RateLimitedLog
from fleet.bridge.ingest import Ingest
from fleet.redis_values import text

log = logging.getLogger("fleet.bridge.pump")

#: A queued command is a message (at most ``MAX_MESSAGE_BYTES``) and its sender.
MAX_QUEUED_BYTES = 2 * schemas.MAX_MESSAGE_BYTES


class CommandPump:
    def __init__(self, client: redis.Redis, ingest: Ingest, counters: Counters, poll_s: float = 0.5):
        self._redis = client
        self._ingest = ingest
        self._counters = counters
        self._poll_s = poll_s
        self._stop = threading.Event()
        self._errors = RateLimitedLog(log)
        self._thread = threading.Thread(target=self._run, name="command-pump", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._redis.brpop([keys.COMMANDS, keys.REQUESTS], timeout=self._poll_s)
            except (redis.ConnectionError, redis.TimeoutError) as exc:
                self._errors.log(logging.ERROR, "down", f"Redis unreachable, retrying: {exc}")
                self._stop.wait(0.5)
                continue
            if item is None:
                continue
            key, raw = text(item[0]), text(item[1])
            kind = "command" if key == keys.COMMANDS else "request"
            try:
                # The protocol's rules: what the bridge writes back (the channel and reply list of
                # a command are named after its ids) must be valid text.
                payload = parse(raw, max_bytes=MAX_QUEUED_BYTES)
            except ProtocolError as exc:
                self._counters.incr(f"dropped.{kind}.{exc.code}")
                self._errors.log(logging.WARNING, kind, f"dropped {kind} from {key}: {exc}")
                continue
            if kind == "command":
                self._ingest.submit_command(payload)
            else:
                self._ingest.submit_request(payload)
