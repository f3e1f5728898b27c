"""``manage.py purge_telemetry``: delete telemetry history older than the retention period, now.

The running bridge already does this every ``FLEETDECK_TELEMETRY_PURGE_PERIOD_S``; this is for a
database whose bridge is stopped, or a shorter retention applied at once (``--days``).
"""

from __future__ import annotations

from typing import Any

from django.core.management.base import BaseCommand, CommandError, CommandParser

from fleet import retention
from fleet.domain.env import SettingsError


class Command(BaseCommand):
    help = "Delete telemetry samples older than FLEETDECK_TELEMETRY_RETENTION_DAYS (default 30)."

    def add_arguments(self, parser: CommandParser) -> None:
        parser.add_argument("--days", type=int, help="retention in days (overrides the setting)")
        parser.add_argument("--dry-run", action="store_true", help="only count what would be deleted")

    def handle(self, *args: Any, **options: Any) -> None:
        days = options["days"]
        if days is None:
            try:
                days = retention.retention_days()
            except SettingsError as exc:
                raise CommandError(str(exc)) from None
        if days < 1:
            self.stderr.write("--days must be at least 1")
            raise SystemExit(2)
        before = f"older than {days} days (before {retention.cutoff(days):%Y-%m-%d %H:%M})"
        if options["dry_run"]:
            self.stdout.write(f"{retention.expired(days)} telemetry samples {before}")
            return
        self.stdout.write(f"deleted {retention.purge(days)} telemetry samples {before}")
