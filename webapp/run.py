"""``python -m webapp.run [--host H] [--port P] [--no-fleet] [launcher options]``: the whole ground
station with a simulated fleet on one machine (what ``./fleetdeck run`` calls).

In order: a Redis (``REDIS_URL`` if set, else a private one, exported to every process), the
database migrations and the operator account (created on first run); then the launcher's
supervisor (:mod:`agent.launch.supervisor`) runs the ASGI web server (daphne), the fleet bridge, a
Celery worker and the simulated fleet: its simulator and, once that listens, one agent per drone
(by default ``-n 3 --sensor``: also one temperature sensor per drone). A process that dies is
restarted with back-off, logged, while the others go on. Once the web server answers, it prints
the URL and how to log in. SIGINT (Ctrl-C, or sent to this process alone) and SIGTERM stop
everything alike: the web server and the worker first, then the fleet, then the bridge; the
private Redis last, at exit.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import socket
import sys
import tempfile
import threading
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from agent.launch.fleet import (
    STAGE_SENSOR,
    STAGE_SIMULATOR,
    PreparedFleet,
    add_fleet_arguments,
    check_fleet_arguments,
    prepare_fleet,
    start_fleet,
)
from agent.launch.plan import LaunchError
from agent.launch.supervisor import Child, Supervisor
from agent.ros_env import apply_defaults
from agent.ros_spin import StopRequest
from fleet.domain.env import redacted

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_FLEET = ["-n", "3", "--sensor"]
#: Seconds a process gets to stop after SIGINT when there is no fleet (whose ``--grace`` says it).
DEFAULT_GRACE_S = 10.0
OPERATOR_ENV = "FLEETDECK_OPERATOR"
PASSWORD_ENV = "FLEETDECK_OPERATOR_PASSWORD"


def say(text: str) -> None:
    sys.stdout.write(f"fleetdeck: {text}\n")
    sys.stdout.flush()


def parse_args(argv: list[str] | None) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(
        prog="./fleetdeck run",
        description="Run the ground station with a simulated fleet; other options go to the launcher "
        "(python -m agent.launch --help), default: -n 3 --sensor.",
    )
    parser.add_argument("--host", default=os.environ.get("FLEETDECK_HOST", "127.0.0.1"), help="web address")
    parser.add_argument(
        "--port", type=int, default=int(os.environ.get("FLEETDECK_PORT", "8000")), help="web port (8000)"
    )
    parser.add_argument("--no-fleet", action="store_true", help="ground station only, no simulated drones")
    args, fleet = parser.parse_known_args(argv)
    if not 0 < args.port < 65536:
        parser.error(f"--port: {args.port} is not a TCP port")
    return args, fleet or list(DEFAULT_FLEET)


def check_port_free(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise SystemExit(
                f"fleetdeck: cannot serve on {host}:{port} ({exc.strerror}); use --port"
            ) from None


def start_redis() -> str:
    """``REDIS_URL``, or a private server that ignores the terminal's Ctrl-C: it must outlive the
    processes that still write to it while they stop, and is stopped last, at exit."""
    from webapp.redis_server import ensure_redis

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # inherited by the child
    try:
        url = ensure_redis()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    os.environ["REDIS_URL"] = url
    return url


@dataclass
class Operator:
    username: str
    password: str | None  # None: not known to this script (chosen by the user, or reset)
    token: str | None  # None: not known to this script (issued elsewhere; only digests are stored)
    created: bool


def prepare_database(var_dir: Path) -> Operator:
    """Migrate, and make sure the operator account exists; its generated password and the API
    token this script issued are kept in ``var/operator.json`` (mode 0600) so that later runs can
    print them again (the database keeps only the token's digest)."""
    import django
    from django.core.management import call_command

    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")
    django.setup()
    from django.contrib.auth import get_user_model
    from django.db import connections

    from accounts.models import ApiToken
    from accounts.tokens import issue_token, user_of_token
    from webapp.private_files import private_dir, write_private

    say("applying database migrations")
    call_command("migrate", interactive=False, verbosity=0)
    username = os.environ.get(OPERATOR_ENV, "operator").strip() or "operator"
    saved_path = var_dir / "operator.json"
    on_disk = json.loads(saved_path.read_text()) if saved_path.is_file() else {}
    saved = dict(on_disk)
    user = get_user_model().objects.filter(username=username).first()
    created = user is None
    if user is None:
        chosen = os.environ.get(PASSWORD_ENV, "").strip()
        password = chosen or secrets.token_urlsafe(12)
        call_command("create_operator", username, password=password, stdout=open(os.devnull, "w"))  # noqa: SIM115
        user = get_user_model().objects.get(username=username)
        saved = {"username": username, "password": None if chosen else password}
    elif saved.get("username") != username:
        saved = {"username": username, "password": None}
    token = saved.get("token")
    if token is not None and getattr(user_of_token(token), "pk", None) != user.pk:
        token = saved["token"] = None  # revoked or replaced since
    if token is None and not ApiToken.objects.filter(user=user).exists():
        token = saved["token"] = issue_token(user)
    if saved != on_disk:
        private_dir(var_dir)  # not there yet when the database is not SQLite
        write_private(saved_path, json.dumps(saved))
    shown: str | None = saved.get("password")
    if shown is not None and not user.check_password(shown):
        shown = None  # changed since: do not print a stale one
    connections.close_all()
    return Operator(username, shown, token, created)


#: Shutdown order (higher first): no new requests or missions, then the fleet, then the bridge
#: that records it going; the fleet's own stages lie in between.
STAGE_BRIDGE = STAGE_SIMULATOR - 1
STAGE_WORKER = STAGE_SENSOR + 1
STAGE_WEB = STAGE_WORKER + 1


def ground_children(host: str, port: int) -> list[Child]:
    """The ground station's own processes; the fleet's come from :mod:`agent.launch.fleet`."""
    python = sys.executable
    return [
        Child(
            "web", [python, "-m", "daphne", "-b", host, "-p", str(port), "webapp.asgi:application"], STAGE_WEB
        ),
        Child("bridge", [python, "manage.py", "fleet_bridge"], STAGE_BRIDGE, hold_signals=True),
        Child("worker", worker_argv(python), STAGE_WORKER),
    ]


#: Missions one worker process runs at once (threads: a mission mostly waits on its drones).
DEFAULT_MISSION_SLOTS = 64


def worker_argv(python: str) -> list[str]:
    """The Celery worker: missions on threads, both queues, and beat (the one beat of this
    deployment: a second worker on another host runs without ``-B``, docs/missions.md)."""
    from fleet.domain.env import env_int

    slots = str(env_int("FLEETDECK_MISSION_SLOTS", DEFAULT_MISSION_SLOTS, minimum=1))
    return [
        *[python, "-m", "celery", "-A", "webapp", "worker", "-B", "--pool", "threads"],
        *["--concurrency", slots, "-Q", "missions,housekeeping", "--loglevel", "INFO"],
    ]


def banner(url: str, operator: Operator, redis_url: str) -> str:
    if operator.password is not None:
        login = f"user {operator.username!r}, password {operator.password!r}"
    else:
        login = (
            f"user {operator.username!r} with the password you chose (or: python manage.py "
            f"create_operator {operator.username} --reset-password --password NEW)"
        )
    first = " (created now)" if operator.created else ""
    live = f"{url.replace('http', 'ws', 1)}/ws/fleet"
    if operator.token is not None:
        token = [
            f"  API token: {operator.token}",
            f"    curl -H 'Authorization: Token {operator.token}' {url}/api/drones",
            f"  API docs: {url}/api/docs     live stream: {live}?token={operator.token}",
        ]
    else:
        token = [
            f"  API token: issued earlier, not known to this script (python manage.py create_operator "
            f"{operator.username} --token issues a new one, replacing it)",
            f"  API docs: {url}/api/docs     live stream: {live}",
        ]
    return "\n".join(
        [
            "",
            f"  Fleetdeck ground station: {url}/",
            f"  Operator{first}: {login}",
            f"    log in at {url}/ for the fleet map, or browse {url}/api/drones",
            *token,
            f"  Redis: {redacted(redis_url)}     Ctrl-C stops everything.",
            "",
        ]
    )


def announce_when_up(url: str, text: str, stop: threading.Event, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not stop.is_set() and time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"{url}/healthz", timeout=1) as response:
                if response.status == 200:
                    sys.stdout.write(text + "\n")
                    sys.stdout.flush()
                    return
        except OSError:
            pass
        stop.wait(0.5)
    if not stop.is_set():
        say(f"the web server did not answer on {url}/healthz within {timeout_s:.0f} s; see its output")


def main(argv: list[str] | None = None) -> int:
    with StopRequest() as stop:  # from the start: a stop during a migration waits for its end
        args, fleet_argv = parse_args(argv)
        fleet_args = None if args.no_fleet else parse_fleet_args(fleet_argv)
        check_port_free(args.host, args.port)
        with tempfile.TemporaryDirectory(prefix="fleetdeck-fleet-") as tmp:
            try:
                fleet = (
                    None if fleet_args is None else prepare_fleet(fleet_args, fleet_args.workdir or Path(tmp))
                )
            except LaunchError as exc:
                sys.stderr.write(f"fleetdeck: {exc}\n")
                return 2
            os.chdir(ROOT)
            redis_url = start_redis()
            say(f"Redis at {redacted(redis_url)}")
            from webapp.settings import VAR_DIR

            operator = None if stop.is_set() else prepare_database(VAR_DIR)
            if operator is None or stop.is_set():
                say(f"stopped by {stop.name()} before the ground station started")
                return 0
            return serve(args, fleet, banner(f"http://{args.host}:{args.port}", operator, redis_url), stop)


def parse_fleet_args(argv: list[str]) -> argparse.Namespace:
    """The launcher's options, as ``python -m agent.launch`` takes them; the fleet's keys go to
    the bridge's keystore unless ``--keystore`` says otherwise, so the ground knows its drones."""
    parser = argparse.ArgumentParser(prog="./fleetdeck run", description="the simulated fleet")
    add_fleet_arguments(parser)
    args = parser.parse_args(argv)
    check_fleet_arguments(parser, args)
    if args.keystore is None:
        args.keystore = ground_keystore()
    return args


def ground_keystore() -> Path:
    """The bridge's keystore (``FLEETDECK_KEYSTORE``, by default ``keys`` in ``FLEETDECK_VAR_DIR``
    as webapp/settings.py resolves them); :func:`serve` exports it, so the bridge reads this one."""
    var_dir = Path(os.environ.get("FLEETDECK_VAR_DIR") or ROOT / "var")
    return Path(os.environ.get("FLEETDECK_KEYSTORE") or var_dir / "keys").resolve()


def serve(args: argparse.Namespace, fleet: PreparedFleet | None, text: str, stop: StopRequest) -> int:
    """Run the ground station's processes and the fleet under one supervisor until ``stop``."""
    apply_defaults()  # inherited by every child
    os.environ["FLEETDECK_KEYSTORE"] = str(ground_keystore())
    grace_s = fleet.args.grace if fleet is not None else DEFAULT_GRACE_S
    supervisor = Supervisor(grace_s=grace_s, name="fleetdeck")
    url = f"http://{args.host}:{args.port}"

    def start() -> None:
        for child in ground_children(args.host, args.port):
            supervisor.start(child)
        if fleet is not None:
            start_fleet(supervisor, fleet, stop)
        threading.Thread(target=announce_when_up, args=(url, text, stop), daemon=True).start()

    return supervisor.run(start, stop, "the ground station")


if __name__ == "__main__":
    sys.exit(main())
