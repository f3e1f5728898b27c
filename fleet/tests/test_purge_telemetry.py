"""``manage.py purge_telemetry`` deletes history older than the retention, nothing newer."""

from __future__ import annotations

from datetime import timedelta
from io import StringIO

import pytest
from django.core.management import CommandError, call_command
from django.utils import timezone

from fleet.models import TelemetrySample


@pytest.mark.django_db
def test_it_deletes_only_samples_older_than_the_retention(monkeypatch: pytest.MonkeyPatch) -> None:
    now = timezone.now()
    for days in (40, 31, 29, 1):
        TelemetrySample.objects.create(drone_id="d1", timestamp=now - timedelta(days=days), data={"d": days})
    monkeypatch.setenv("FLEETDECK_TELEMETRY_RETENTION_DAYS", "30")
    out = StringIO()
    call_command("purge_telemetry", "--dry-run", stdout=out)
    assert out.getvalue().startswith("2 telemetry samples")
    assert TelemetrySample.objects.count() == 4
    call_command("purge_telemetry", stdout=StringIO())
    assert sorted(s.data["d"] for s in TelemetrySample.objects.all()) == [1, 29]
    call_command("purge_telemetry", "--days", "2", stdout=StringIO())
    assert [s.data["d"] for s in TelemetrySample.objects.all()] == [1]


def test_a_bad_retention_setting_stops_it_with_one_message_naming_the_variable(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("FLEETDECK_TELEMETRY_RETENTION_DAYS", "30d")
    with pytest.raises(CommandError, match=r"FLEETDECK_TELEMETRY_RETENTION_DAYS='30d' is not an integer"):
        call_command("purge_telemetry", stdout=StringIO())


@pytest.mark.django_db
def test_beat_runs_the_purge_task_which_keeps_the_retention(monkeypatch: pytest.MonkeyPatch) -> None:
    from fleet.tasks import purge_telemetry_task
    from webapp.celery import HOUSEKEEPING_QUEUE, app

    app.finalize()
    entry = next(e for e in app.conf.beat_schedule.values() if e["task"] == "fleet.purge_telemetry")
    assert entry["schedule"] == 3600 and entry["options"]["queue"] == HOUSEKEEPING_QUEUE
    now = timezone.now()
    for days in (40, 1):
        TelemetrySample.objects.create(drone_id="d1", timestamp=now - timedelta(days=days), data={"d": days})
    monkeypatch.setenv("FLEETDECK_TELEMETRY_RETENTION_DAYS", "30")
    assert purge_telemetry_task() == 1
    assert [s.data["d"] for s in TelemetrySample.objects.all()] == [1]
