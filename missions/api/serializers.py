"""Query parameters, request and response bodies of the missions API.

Responses are built from the records by these serializers, so that the OpenAPI schema is what
clients receive. Times are ms since the epoch, as in the rest of the API and on the websockets;
``start_at`` is given as ISO-8601 at launch (a person writes it) and read back as ``startAtMs``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from agent.protocol.schemas import DRONE_ID_PATTERN
from fleet.api.serializers import QuerySerializer
from missions.engine.api import ON_END_CHOICES
from missions.engine.causes import Cause, MissionStatus
from missions.models import Mission

STATUSES = [s.value for s in MissionStatus]
CAUSES = [c.value for c in Cause]
MAX_PAGE_SIZE = 100


class MissionListQuery(QuerySerializer):
    status = serializers.ListField(
        child=serializers.ChoiceField(choices=STATUSES),
        required=False,
        default=list,
        help_text="Only missions in one of these statuses (repeatable).",
    )
    author = serializers.CharField(required=False, help_text="Only missions launched by this user name.")
    drone = serializers.RegexField(
        DRONE_ID_PATTERN, required=False, help_text="Only missions that held this drone."
    )
    page = serializers.IntegerField(required=False, min_value=1, help_text="Page number, from 1.")
    page_size = serializers.IntegerField(
        required=False, min_value=1, max_value=MAX_PAGE_SIZE, help_text="Missions per page (20)."
    )


class LaunchSerializer(serializers.Serializer):
    """The launch body (JSON); for the schema only: the rules are :func:`missions.launch.check_launch`'s."""

    # A declared field; DRF's metaclass leaves Field.source alone.
    source = serializers.CharField(help_text="The mission's Python source (docs/missions-dsl.md).")  # type: ignore[assignment]
    name = serializers.CharField(
        required=False, help_text="Shown in the history (default: mission, or the file's name)."
    )
    on_end = serializers.ChoiceField(
        choices=list(ON_END_CHOICES),
        required=False,
        help_text="What its drones do when it fails or is cancelled (hold by default).",
    )
    start_at = serializers.DateTimeField(
        required=False, help_text="ISO-8601 with a time zone: not before then (default: now)."
    )


class UploadSerializer(LaunchSerializer):
    """A ``multipart/form-data`` launch: the ``.py`` file, and the other fields beside it."""

    source = None  # type: ignore[assignment]  # the file takes its place
    file = serializers.FileField(help_text="The mission's .py file, UTF-8.")


class ProblemSerializer(serializers.Serializer):
    line = serializers.IntegerField(help_text="1-based.")
    column = serializers.IntegerField(help_text="0-based, as Python reports it.")
    message = serializers.CharField()
    kind = serializers.ChoiceField(choices=["syntax", "security"])


class ValidationResultSerializer(serializers.Serializer):
    valid = serializers.BooleanField()
    problems = ProblemSerializer(many=True)


class InvalidSourceSerializer(serializers.Serializer):
    code = serializers.CharField(help_text="invalid_source")
    detail = serializers.CharField()
    problems = ProblemSerializer(many=True)


@extend_schema_field(OpenApiTypes.INT)
class MsField(serializers.Field):
    """A time as ms since the epoch (``null`` when not yet)."""

    def to_representation(self, value: datetime) -> int:
        return int(value.timestamp() * 1000)


class MissionSerializer(serializers.ModelSerializer):
    """A mission in the history."""

    status = serializers.ChoiceField(choices=STATUSES)
    cause = serializers.SerializerMethodField(help_text="Why it ended; null while it has not.")
    causeMessage = serializers.SerializerMethodField()
    onEnd = serializers.CharField(source="on_end")
    failingLine = serializers.IntegerField(
        source="line", allow_null=True, help_text="The source line it failed on, if it failed on one."
    )
    author = serializers.CharField(source="author_name")
    createdMs = MsField(source="created_at")
    startAtMs = MsField(source="start_at", allow_null=True)
    startedMs = MsField(source="started_at", allow_null=True)
    endedMs = MsField(source="ended_at", allow_null=True)
    activeDrones = serializers.ListField(source="active_drones", child=serializers.CharField())
    usedDrones = serializers.SerializerMethodField(help_text="Every drone it has held, first taken first.")
    plugins = serializers.ListField(child=serializers.DictField())

    class Meta:
        model = Mission
        fields = [
            "id",
            "name",
            "status",
            "paused",
            "cause",
            "causeMessage",
            "detail",
            "failingLine",
            "onEnd",
            "author",
            "createdMs",
            "startAtMs",
            "startedMs",
            "endedMs",
            "plugins",
            "activeDrones",
            "usedDrones",
            "worker",
        ]
        extra_kwargs = {"worker": {"help_text": "host:pid of the worker that ran it (blank: none yet)."}}

    @extend_schema_field(serializers.ChoiceField(choices=CAUSES, allow_null=True))
    def get_cause(self, mission: Mission) -> str | None:
        return mission.cause or None

    @extend_schema_field(serializers.ListField(child=serializers.CharField()))
    def get_usedDrones(self, mission: Mission) -> list[str]:
        return [row.drone_id for row in sorted(mission.drones.all(), key=lambda row: row.id)]

    @extend_schema_field(serializers.CharField(allow_null=True))
    def get_causeMessage(self, mission: Mission) -> str | None:
        return Cause(mission.cause).message if mission.cause else None


class LogLineSerializer(serializers.Serializer):
    atMs = serializers.IntegerField(source="at_ms")
    subroutine = serializers.CharField(help_text="main, a subroutine, or engine (the platform's notes).")
    text = serializers.CharField()


class TraceStepSerializer(serializers.Serializer):
    atMs = serializers.IntegerField(source="at_ms")
    line = serializers.IntegerField()
    subroutine = serializers.CharField()
    blockId = serializers.CharField(source="block_id", allow_blank=True)


@extend_schema_field(OpenApiTypes.OBJECT)
class EventField(serializers.Field):
    """``kind`` and the event's fields, as on the ``/ws/missions`` stream (docs/api.md)."""

    def to_representation(self, event: Any) -> dict[str, Any]:
        return {"kind": event.kind, **event.data}


class MissionDetailSerializer(MissionSerializer):
    """A mission with its source and everything recorded about it. ``trace``: the latest
    ``TRACE_LIMIT`` steps, oldest first (``traceTotal`` counts them all); ``tracks``: per drone, its
    positions from the telemetry history stamped with this mission, ``[ms, lat, lon, alt AMSL]``."""

    # A declared field; DRF's metaclass leaves Field.source alone.
    source = serializers.CharField()  # type: ignore[assignment]
    logs = LogLineSerializer(many=True, source="log_lines.all")
    events = serializers.ListField(child=EventField(), source="events.all")
    trace = serializers.SerializerMethodField()
    traceTotal = serializers.SerializerMethodField()
    tracks = serializers.SerializerMethodField()

    class Meta(MissionSerializer.Meta):
        fields = [*MissionSerializer.Meta.fields, "source", "logs", "events", "trace", "traceTotal", "tracks"]

    @extend_schema_field(TraceStepSerializer(many=True))
    def get_trace(self, mission: Mission) -> list[dict[str, Any]]:
        return list(TraceStepSerializer(self.context["trace"], many=True).data)

    @extend_schema_field(OpenApiTypes.INT)
    def get_traceTotal(self, mission: Mission) -> int:
        return self.context["trace_total"]

    @extend_schema_field(
        serializers.DictField(
            child=serializers.ListField(child=serializers.ListField(child=serializers.FloatField()))
        )
    )
    def get_tracks(self, mission: Mission) -> dict[str, list[list[float]]]:
        return self.context["tracks"]
