"""What a Celery worker does for missions when it starts: spare sandboxes started ahead of the first
mission (``warm_up``) in each process that runs missions, and one reaping of missions left
``running`` by a worker that is gone (after a reboot of everything, all of them), by each worker of
the missions queue. When it is told
to stop (SIGTERM, SIGINT: Celery's warm shutdown), it cancels the missions it runs, which end
properly (their drones get ``on_end``) before it exits."""

from __future__ import annotations

import logging
import threading
from typing import Any

from celery.concurrency.prefork import TaskPool as PreforkPool
from celery.signals import worker_process_init, worker_ready, worker_shutting_down

from missions.keys import MISSIONS_QUEUE

log = logging.getLogger("missions.worker")


def _warm_up() -> None:
    from missions.engine.api import warm_up

    warm_up()


@worker_process_init.connect
def _on_pool_process(**_: Any) -> None:
    """A prefork or solo pool's process: it runs the missions."""
    _warm_up()


@worker_ready.connect
def _on_ready(sender: Any = None, **_: Any) -> None:
    """The worker's main process, if it takes missions: spares (unless its pool is of processes,
    which warm up themselves) and one reaping."""
    queues = {queue.name for queue in getattr(getattr(sender, "task_consumer", None), "queues", [])}
    if queues and MISSIONS_QUEUE not in queues:
        return  # not a mission worker: neither sandboxes nor missions are its business
    if not isinstance(getattr(sender, "pool", None), PreforkPool):
        _warm_up()
    threading.Thread(target=_reap_once, name="missions-reap-at-start", daemon=True).start()


@worker_shutting_down.connect
def _on_stopping(**_: Any) -> None:
    """Called in the signal handler: the cancels go out from a thread of their own."""
    from missions.runner import cancel_all

    threading.Thread(target=cancel_all, name="missions-cancel-at-stop", daemon=True).start()


def _reap_once() -> None:
    from django.db import connection

    from fleet.api.deps import get_fleet_client
    from missions.reaper import reap

    try:
        ended = reap(get_fleet_client())
        if ended:
            log.warning("at start: ended %d missions whose worker had stopped: %s", len(ended), ended)
    except Exception:
        log.exception("at start: reaping missions failed (beat tries again)")
    finally:
        connection.close()
