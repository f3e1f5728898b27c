"""The Celery tasks of the missions; each delegates to the module that does the work.

``missions.run`` acknowledges its message when it starts (``acks_late=False``): a worker that dies
mid-mission never has the mission delivered again (the reaper ends it instead), and a duplicate
delivery finds the mission claimed and does nothing.
"""

from __future__ import annotations

from celery import shared_task

from fleet.api.deps import get_fleet_client
from missions import dispatch, reaper, runner


@shared_task(name="missions.run", acks_late=False, ignore_result=True)
def run_mission_task(mission_id: str) -> None:
    runner.execute(mission_id)


@shared_task(name="missions.reap", ignore_result=True)
def reap_task() -> None:
    reaper.reap(get_fleet_client())


@shared_task(name="missions.dispatch", ignore_result=True)
def dispatch_task() -> None:
    dispatch.due()
