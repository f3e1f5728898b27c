"""``manage.py purge_telemetry``: delete telemetry history older than the retention period."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from django.core.management.base import BaseCommand, CommandParser
from django.utils import timezone

from fleet.models import TelemetrySample
from webapp.env import env_int


class Command(BaseCommand):
    help = "Delete telemetry samples older than FLEETDECK_TELEMETRY_RETENTION_DAYS (default 30)."

    def add_arguments(self, parser: CommandParser) -> None:
        parser.add_argument("--days", type=int, help="retention in days (overrides the setting)")
        parser.add_argument("--dry-run", action="store_true", help="only count what would be deleted")

    def handle(self, *args: Any, **options: Any) -> None:
        days = options["days"]
        if days is None:
            days = env_int("FLEETDECK_TELEMETRY_RETENTION_DAYS", 30, minimum=1)
        if days < 1:
            self.stderr.write("--days must be at least 1")
            raise SystemExit(2)
        cutoff = timezone.now() - timedelta(days=days)
        old = TelemetrySample.objects.filter(timestamp__lt=cutoff)
        if options["dry_run"]:
            self.stdout.write(
                f"{old.count()} telemetry samples older than {days} days (before {cutoff:%Y-%m-%d %H:%M})"
            )
            return
        deleted, _ = old.delete()
        self.stdout.write(
            f"deleted {deleted} telemetry samples older than {days} days (before {cutoff:%Y-%m-%d %H:%M})"
        )
