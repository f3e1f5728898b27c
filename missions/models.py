"""Database tables of the missions: one row per mission (what was launched and how it ended), and
its log lines, trace steps, events and drones.

Log lines and trace steps are the write-heavy part (a busy mission logs and steps many times a
second): they are written in batches by :mod:`missions.writer`, never a row per call. The status
follows the engine's vocabulary (:class:`missions.engine.causes.MissionStatus`): ``pending`` until
a worker claims the mission, ``running``, then ``finished``, ``failed`` or ``cancelled`` with a cause.
"""

from __future__ import annotations

import secrets

from django.conf import settings
from django.db import models

from missions.engine.api import ON_END_CHOICES
from missions.engine.causes import Cause, MissionStatus

STATUS_CHOICES = [(s.value, s.value) for s in MissionStatus]
CAUSE_CHOICES = [(c.value, c.value) for c in Cause]
FINAL_STATUSES = [s.value for s in MissionStatus if s.final]


def new_mission_id() -> str:
    """Random, so that ids never repeat across databases sharing one Redis (drone records and
    the mission keys in Redis name missions by id)."""
    return f"m{secrets.token_hex(8)}"


class Mission(models.Model):
    id = models.CharField(primary_key=True, max_length=32, default=new_mission_id, editable=False)
    name = models.CharField(max_length=200)
    source = models.TextField()
    on_end = models.CharField(max_length=8, choices=[(c, c) for c in ON_END_CHOICES], default="hold")
    status = models.CharField(max_length=10, choices=STATUS_CHOICES, default=MissionStatus.PENDING.value)
    paused = models.BooleanField(default=False)
    cause = models.CharField(max_length=20, choices=CAUSE_CHOICES, blank=True)
    detail = models.TextField(blank=True)
    #: The source line where the mission failed, when it failed on one.
    line = models.PositiveIntegerField(null=True, blank=True)
    author = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL, related_name="+"
    )
    #: The author's name when the mission was launched (kept when the account goes).
    author_name = models.CharField(max_length=150, blank=True)
    created_at = models.DateTimeField(auto_now_add=True, db_index=True)
    #: Not before this (None: as soon as a worker is free).
    start_at = models.DateTimeField(null=True, blank=True)
    #: When the mission was last handed to the broker (None: not yet; scheduled missions wait).
    enqueued_at = models.DateTimeField(null=True, blank=True)
    started_at = models.DateTimeField(null=True, blank=True)
    ended_at = models.DateTimeField(null=True, blank=True)
    #: ``host:pid`` of the worker that claimed it.
    worker = models.CharField(max_length=200, blank=True)
    plugins = models.JSONField(default=list, blank=True)
    #: The drones it holds now (those it has ever held are its :class:`MissionDrone` rows).
    active_drones = models.JSONField(default=list, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        indexes = [models.Index(fields=["status", "created_at"], name="missions_status_created")]

    def __str__(self) -> str:
        return f"{self.id} {self.name!r} ({self.status})"

    @property
    def final(self) -> bool:
        return MissionStatus(self.status).final


class MissionDrone(models.Model):
    """A drone the mission has held (``usedDrones``, in the order it first took them, and what
    the history's drone filter queries)."""

    mission = models.ForeignKey(Mission, on_delete=models.CASCADE, related_name="drones")
    drone_id = models.CharField(max_length=64, db_index=True)

    class Meta:
        constraints = [models.UniqueConstraint(fields=["mission", "drone_id"], name="missions_drone_once")]


class MissionLogLine(models.Model):
    mission = models.ForeignKey(Mission, on_delete=models.CASCADE, related_name="log_lines")
    at_ms = models.BigIntegerField()
    #: ``main``, a subroutine's name, or ``engine`` for the platform's own notes.
    subroutine = models.CharField(max_length=64)
    text = models.TextField()

    class Meta:
        ordering = ["id"]


class MissionTraceStep(models.Model):
    mission = models.ForeignKey(Mission, on_delete=models.CASCADE, related_name="trace_steps")
    at_ms = models.BigIntegerField()
    line = models.PositiveIntegerField()
    subroutine = models.CharField(max_length=64)
    block_id = models.CharField(max_length=64, blank=True)

    class Meta:
        ordering = ["id"]


class MissionEvent(models.Model):
    """What happened to the mission as a whole: its statuses, pause and resume, cancel requests,
    its drones and plugins changing; ``data`` holds the event's fields."""

    class Kind(models.TextChoices):
        STATUS = "status"
        PAUSE = "pause"
        RESUME = "resume"
        CANCEL = "cancel"
        DRONES = "drones"
        PLUGINS = "plugins"

    mission = models.ForeignKey(Mission, on_delete=models.CASCADE, related_name="events")
    at_ms = models.BigIntegerField()
    kind = models.CharField(max_length=8, choices=Kind.choices)
    data = models.JSONField(default=dict)

    class Meta:
        ordering = ["id"]
