"""Query parameters and response bodies of the drones API.

Query serializers validate and name every bad parameter (an unknown one included: a typo such as
``?stat=ready`` must not silently return every drone). Response serializers *are* the output: views
pass domain objects through them, so the OpenAPI schema drf-spectacular derives from them is what
clients receive. Telemetry, commands and statuses are described by the shared protocol schemas
(:mod:`fleet.api.openapi`) rather than retyped here. Times are milliseconds since the epoch, as on
the wire and on the websocket.
"""

from __future__ import annotations

from typing import Any

from django.conf import settings
from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from agent.protocol.schemas import DRONE_ID_PATTERN, SENSOR_SCHEMA
from fleet.api.openapi import COMMAND_STATUS_REF, TELEMETRY_REF
from fleet.domain import errors as domain_errors
from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import DroneState, ErrorCode, WarningCode

#: The sections of a drone document (the ``data`` query parameter).
DATA_SECTIONS = ("info", "telem", "sensors")
SENSOR_TYPE_PATTERN = SENSOR_SCHEMA["properties"]["type"]["pattern"]
#: Choices of the enumerations, named in the schema by SPECTACULAR_SETTINGS["ENUM_NAME_OVERRIDES"].
DRONE_STATES = [state.value for state in DroneState]
DRONE_ERRORS = [code.value for code in ErrorCode]
DRONE_WARNINGS = [code.value for code in WarningCode]
#: Parameters any endpoint accepts besides its own (DRF's format override, e.g. ``?format=json``).
COMMON_PARAMETERS = frozenset({"format"})


# -- query parameters -------------------------------------------------------------------------


class QuerySerializer(serializers.Serializer):
    """Base of the query serializers: refuses parameters it does not declare, and empty values
    (DRF reads ``?wait=`` on an optional field as if the parameter were absent: a client that
    meant to wait would get an answer that did not)."""

    def validate(self, attrs: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(self.initial_data) - set(self.fields) - COMMON_PARAMETERS)
        if unknown:
            raise serializers.ValidationError(
                {
                    name: [f"unknown query parameter; expected one of {sorted(self.fields)}"]
                    for name in unknown
                }
            )
        values = getattr(self.initial_data, "getlist", lambda name: [self.initial_data[name]])
        empty = sorted(n for n in self.fields.keys() if n in self.initial_data and "" in values(n))  # noqa: SIM118
        if empty:
            raise serializers.ValidationError(
                {name: ["must not be empty: give a value or leave the parameter out"] for name in empty}
            )
        return attrs


def _repeatable(child: serializers.Field, help_text: str) -> serializers.ListField:
    return serializers.ListField(child=child, required=False, default=list, help_text=help_text)


class DroneDataQuery(QuerySerializer):
    data = _repeatable(  # type: ignore[assignment]  # a declared field; DRF's metaclass leaves the property
        serializers.ChoiceField(choices=DATA_SECTIONS),
        "Sections to return (repeatable); all of them when absent.",
    )


class DroneListQuery(DroneDataQuery):
    state = _repeatable(
        serializers.ChoiceField(choices=DRONE_STATES),
        "Only drones in one of these states (repeatable).",
    )
    sensors = _repeatable(
        serializers.RegexField(SENSOR_TYPE_PATTERN),
        "Only drones with all of these sensors attached (repeatable).",
    )


class CommandQuery(QuerySerializer):
    wait = serializers.ChoiceField(
        choices=["start", "end"],
        required=False,
        help_text="Wait for the command's first status (`start`) or its last one (`end`: finish, "
        "success, failure, cancel, stop) and return it in `status`.",
    )
    timeout = serializers.FloatField(
        required=False,
        default=10.0,
        min_value=0.01,
        max_value=settings.FLEETDECK_CMD_WAIT_MAX_S,
        help_text="Seconds to wait with `wait`; `status` is null if none arrived by then.",
    )


class LogQuery(QuerySerializer):
    droneId = _repeatable(
        serializers.RegexField(DRONE_ID_PATTERN), "Only lines of these drones (repeatable)."
    )
    loglevel = _repeatable(
        serializers.ChoiceField(choices=[level.value for level in LogLevel]),
        "Only lines of these levels (repeatable).",
    )
    limit = serializers.IntegerField(
        required=False, min_value=1, max_value=100_000, help_text="Only the last N matching lines."
    )


# -- responses --------------------------------------------------------------------------------


@extend_schema_field(TELEMETRY_REF)
class TelemetryField(serializers.JSONField):
    """The drone's latest telemetry message as it sent it."""


@extend_schema_field(COMMAND_STATUS_REF)
class CommandStatusField(serializers.JSONField):
    """A status message about the command, plus ``terminal`` (it will report nothing more)."""


class CurrentCommandSerializer(serializers.Serializer):
    cmd = serializers.CharField()
    cmdId = serializers.CharField(allow_null=True)
    description = serializers.CharField(help_text='As the log shows it: "Takeoff with altitude 3.0m".')
    timestamp = serializers.IntegerField(help_text="When the drone reported it started (ms, ground clock).")


class DroneInfoSerializer(serializers.Serializer):
    """What the ground knows about the drone besides its telemetry (`info`)."""

    droneId = serializers.CharField()
    state = serializers.ChoiceField(choices=DRONE_STATES)
    currentCommand = CurrentCommandSerializer(allow_null=True)
    queuedCommand = serializers.CharField(
        allow_null=True, help_text="Description of a goto waiting for the takeoff to finish."
    )
    sensors = serializers.ListField(child=serializers.CharField(), help_text="Attached sensor types.")
    assignableToMission = serializers.BooleanField()
    mission = serializers.CharField(allow_null=True, help_text="Id of the mission the drone works for.")
    errors = serializers.ListField(child=serializers.ChoiceField(choices=DRONE_ERRORS))  # type: ignore[assignment]  # a declared field; DRF's metaclass leaves the property
    warns = serializers.ListField(child=serializers.ChoiceField(choices=DRONE_WARNINGS))
    lastMessage = serializers.IntegerField(
        allow_null=True, help_text="Last telemetry or status from the agent (ms, ground clock)."
    )


class SensorReadingSerializer(serializers.Serializer):
    type = serializers.CharField()
    timestamp = serializers.IntegerField(help_text="The sensor's clock (ms).")
    value = serializers.JSONField()


class DroneSerializer(serializers.Serializer):
    """One drone; the sections not asked for with `data` are left out."""

    info = DroneInfoSerializer(source="drone.info", required=False)
    telem = TelemetryField(source="telemetry", allow_null=True, required=False)
    sensors = SensorReadingSerializer(source="drone.sensor_data", many=True, required=False)

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        wanted = self.context.get("data") or DATA_SECTIONS
        for name in set(self.fields) - set(wanted):
            self.fields.pop(name)


class CommandAcceptedSerializer(serializers.Serializer):
    cmdId = serializers.CharField(help_text="Echoed by every status about this command.")
    status = CommandStatusField(
        allow_null=True,
        required=False,
        help_text="Only with `wait`: the awaited status, or null if it did not arrive in time.",
    )

    def to_representation(self, instance: Any) -> dict[str, Any]:
        body = super().to_representation(instance)
        if "status" not in instance:  # no wait asked: no status promised
            body.pop("status", None)
        return body


class ErrorSerializer(serializers.Serializer):
    """An error: `code` for programs, `detail` for people."""

    code = serializers.CharField(help_text="Stable machine-readable reason, e.g. drone_manual_mode.")
    detail = serializers.CharField(help_text="What was wrong, for a person.")
    errors = serializers.DictField(  # type: ignore[assignment]  # a declared field; DRF's metaclass leaves the property
        child=serializers.ListField(child=serializers.CharField()),
        required=False,
        help_text="400 only: messages by field (dotted path).",
    )
    droneId = serializers.CharField(required=False)
    missionId = serializers.CharField(required=False)


def _conflict_codes(cls: type[domain_errors.DroneConflict] = domain_errors.DroneConflict) -> list[str]:
    codes = [cls.code]
    for sub in cls.__subclasses__():
        codes += _conflict_codes(sub)
    return codes


#: Every ``code`` a 409 may carry (named ConflictCode in the schema).
CONFLICT_CODES = _conflict_codes()


class ConflictSerializer(serializers.Serializer):
    """Why the drone cannot take the command now (a fleet.domain.errors.DroneConflict)."""

    code = serializers.ChoiceField(choices=CONFLICT_CODES, help_text="Why the drone cannot take it.")
    detail = serializers.CharField(help_text="What was wrong and what is still accepted, for a person.")
    droneId = serializers.CharField()
    missionId = serializers.CharField(required=False, help_text="The mission the drone is assigned to.")
    errors = serializers.ListField(  # type: ignore[assignment]  # a declared field; DRF's metaclass leaves the property
        child=serializers.ChoiceField(choices=DRONE_ERRORS),
        required=False,
        help_text="drone_error_state only: the drone's errors.",
    )
