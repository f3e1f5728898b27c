"""Database tables of the ground (docs/ground-contract.md): the audit trail and the telemetry history.

Live state lives in Redis (written by the bridge); the database keeps what must outlive a restart and
be queried later: every log line of every drone with who caused it, and the telemetry stream in
batches so a mission can be replayed. The bridge is the only writer of both.
"""

from __future__ import annotations

from django.db import models


class EventLog(models.Model):
    """One line of the drone event log (docs/reference.md) plus its source, for the audit trail."""

    class Level(models.TextChoices):
        DEBUG = "DEBUG"
        INFO = "INFO"
        WARN = "WARN"
        ERROR = "ERROR"

    class SourceKind(models.TextChoices):
        USER = "user"
        TOKEN = "token"
        MISSION = "mission"
        GROUND = "ground"
        DRONE = "drone"

    timestamp = models.DateTimeField(db_index=True)
    #: Blank for events of the ground itself (not about one drone).
    drone_id = models.CharField(max_length=64, db_index=True, blank=True)
    level = models.CharField(max_length=5, choices=Level.choices)
    text = models.TextField()
    source_kind = models.CharField(max_length=8, choices=SourceKind.choices)
    #: User name, token owner, mission id or ground component.
    source_name = models.CharField(max_length=150, blank=True)
    mission_id = models.CharField(max_length=64, null=True, blank=True)

    class Meta:
        ordering = ["timestamp", "id"]

    def __str__(self) -> str:
        return f"{self.timestamp:%Y-%m-%d %H:%M:%S} {self.level} {self.drone_id} - {self.text}"


class TelemetrySample(models.Model):
    """One telemetry message as the drone sent it, stamped with the mission the drone worked for."""

    drone_id = models.CharField(max_length=64, db_index=True)
    timestamp = models.DateTimeField(db_index=True)
    mission_id = models.CharField(max_length=64, null=True, blank=True, db_index=True)
    data = models.JSONField()

    class Meta:
        ordering = ["timestamp", "id"]
        indexes = [models.Index(fields=["drone_id", "timestamp"], name="fleet_telem_drone_time")]

    def __str__(self) -> str:
        return f"{self.drone_id} @ {self.timestamp:%Y-%m-%d %H:%M:%S.%f}"
