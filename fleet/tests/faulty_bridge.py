"""``manage.py fleet_bridge`` with a fault armed in one of its threads, for the tests of what a
thread's death does to the bridge (fleet/tests/test_bridge_thread_death.py).

``FLEETDECK_TEST_FAULT`` names the thread; its fault fires once the file named by
``FLEETDECK_TEST_FAULT_FILE`` exists, so that the test decides when: after it saw the bridge work.
Each fault is one the thread's own loop does not catch; the redis writer's is a real one, a
channel name that cannot be encoded (a lone surrogate) put among its writes.

Run: python -m fleet.tests.faulty_bridge (with the bridge's environment)
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any


def _armed() -> bool:
    return os.path.exists(os.environ["FLEETDECK_TEST_FAULT_FILE"])


def _fault(thread: str) -> Exception:
    return RuntimeError(f"fault injected in the {thread} thread")


def _wrap(owner: Any, name: str, before: Callable[..., tuple[Any, ...] | None]) -> None:
    """Replace ``owner.name`` by a function that calls ``before`` with the arguments first; what
    ``before`` returns (when not None) replaces them."""
    original = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        if _armed():
            args = before(*args) or args
        return original(*args, **kwargs)

    setattr(owner, name, wrapper)


def arm(thread: str) -> None:
    import redis

    from fleet.bridge import keys, service
    from fleet.bridge.db_writer import DbWriter
    from fleet.bridge.ingest import Ingest
    from fleet.bridge.redis_writer import RedisWriter

    def unencodable(writer: Any, batch: list[tuple[Any, ...]]) -> tuple[Any, ...]:
        return writer, [*batch, ("pub", keys.cmd_channel("drone01", "\ud800"), "{}")]

    def raise_(*_: Any) -> None:
        raise _fault(thread)

    def exit_(*_: Any) -> None:
        raise SystemExit(3)  # escapes the ingest's catch-all, as no Exception does

    faults: dict[str, Callable[[], None]] = {
        "redis-writer": lambda: _wrap(RedisWriter, "_write", unencodable),
        "ingest": lambda: _wrap(Ingest, "_on_tick", exit_),
        "db-writer": lambda: _wrap(DbWriter, "_insert", raise_),
        "command-pump": lambda: _wrap(redis.Redis, "brpop", raise_),
        "monitor": lambda: _wrap(Ingest, "submit_tick", raise_),
        "ros": lambda: setattr(service, "spin_until_stopped", _spin_then_fail),
    }
    faults[thread]()


def _spin_then_fail(executor: Any, stop: Any, poll_s: float = 0.1) -> None:
    while not stop.is_set():
        if _armed():
            raise _fault("ros")
        executor.spin_once(timeout_sec=poll_s)


if __name__ == "__main__":
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")
    import django

    django.setup()
    arm(os.environ["FLEETDECK_TEST_FAULT"])
    from django.core.management import execute_from_command_line

    execute_from_command_line([sys.argv[0], "fleet_bridge"])
