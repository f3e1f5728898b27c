"""What one ``POST /api/drones/{id}/cmd`` costs the API process, without HTTP or other load.

The command path's latency on a busy machine grows with the work each request does: every database
query and Redis round trip is a wake-up that can wait for a CPU. This runs the real Django stack
(WSGI handler, token authentication, role check, throttle, validation, the fleet client) in this
process against a private Redis server and a fresh SQLite database, one request at a time, and
prints per request: wall time (p50/p99), CPU time, database queries and the Redis commands sent.

Run: .venv/bin/python bench/bench_api.py [--requests 2000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import ROOT, percentile

DRONE = "bench01"


def _setup_django(work: Path, redis_url: str) -> None:
    os.environ.update(
        DJANGO_SETTINGS_MODULE="webapp.settings",
        DATABASE_URL=f"sqlite:///{work / 'db.sqlite3'}",
        DATABASE_CONN_MAX_AGE="60",  # as a gunicorn gthread worker runs it (docs/deployment.md)
        REDIS_URL=redis_url,
        DEBUG="0",
        SECRET_KEY="bench-only-" + os.urandom(16).hex(),
        ALLOWED_HOSTS="testserver",
        LOG_LEVEL="WARNING",
        FLEETDECK_CMD_THROTTLE="1000000/second",  # measure the throttle's cost, not its refusals
        FLEETDECK_DRONE_TIMEOUT_MS="3600000",  # the seeded drone sends nothing more
    )
    sys.path.insert(0, str(ROOT))
    import django
    from django.core.management import call_command

    django.setup()
    call_command("migrate", verbosity=0)


def _command_stats(client: object) -> Counter[str]:
    stats = client.info("commandstats")  # type: ignore[attr-defined]
    return Counter({name.removeprefix("cmdstat_"): value["calls"] for name, value in stats.items()})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=2000)
    args = parser.parse_args()

    from webapp.redis_server import ensure_redis

    redis_url = ensure_redis({})  # always private: the bench writes fd:* keys
    with tempfile.TemporaryDirectory(prefix="bench-api-") as tmp:
        _setup_django(Path(tmp), redis_url)
        import redis
        from django.contrib.auth import get_user_model
        from django.db import connection
        from django.test import Client
        from django.test.utils import CaptureQueriesContext

        from accounts.roles import Role, grant_role
        from accounts.tokens import issue_token
        from fleet.bridge import keys
        from fleet.tests.api_support import FleetSeed

        r = redis.Redis.from_url(redis_url)
        user = get_user_model().objects.create_user("bench")
        grant_role(user, Role.OPERATOR)
        FleetSeed(r).telemetry(DRONE)
        r.set(keys.ALIVE, "1")
        http = Client(HTTP_AUTHORIZATION=f"Token {issue_token(user)}")
        body = {"mode": "action", "cmd": "arm"}

        def post() -> None:
            response = http.post(f"/api/drones/{DRONE}/cmd", body, content_type="application/json")
            if response.status_code != 200:
                raise SystemExit(f"POST answered {response.status_code}: {response.content[:300]!r}")

        for _ in range(100):  # warm up: imports, connections, caches
            post()
        with CaptureQueriesContext(connection) as captured:
            post()
        queries = len(captured)  # now: the next requests reset the connection's query log
        before = _command_stats(r)
        post()
        sent = _command_stats(r) - before
        sent["info"] -= 1  # our own INFO
        walls: list[float] = []
        cpu0 = time.process_time()
        for _ in range(args.requests):
            started = time.perf_counter()
            post()
            walls.append((time.perf_counter() - started) * 1000)
        cpu_ms = (time.process_time() - cpu0) / args.requests * 1000
        r.delete(keys.COMMANDS)
    redis_calls = ", ".join(f"{name} {n}" for name, n in sorted(sent.items()) if n > 0)
    print(f"POST /api/drones/{{id}}/cmd, {args.requests} requests, one at a time, in-process (no HTTP)")
    print(f"  wall per request p50/p99: {percentile(walls, 0.5):.2f} / {percentile(walls, 0.99):.2f} ms")
    print(f"  CPU per request:          {cpu_ms:.2f} ms")
    print(f"  database queries:         {queries}")
    print(f"  Redis commands:           {redis_calls} (commands run inside a script counted too)")


if __name__ == "__main__":
    main()
