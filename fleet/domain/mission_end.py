"""A request to end a mission as the bridge writes it to the mission's end stream and the mission
side reads it back (docs/ground-contract.md): one flat map of strings per stream entry.

Two events make a request: :class:`MissionEndRequested` (error state, manual mode, automatic
return, timeout, a failed command, link loss) and a :class:`SensorLost` of a drone a mission holds
(cause ``sensor``: the mission side decides whether the mission relied on it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from fleet.domain.events import MissionEndCause, MissionEndRequested, SensorLost

#: The fields of every entry; ``sensor`` is added for a lost sensor.
FIELDS = ("droneId", "missionId", "cause", "detail", "atMs")


class MalformedEndRequest(ValueError):
    """A stream entry that is not an end request; the message names what is wrong with it."""


@dataclass(frozen=True, slots=True)
class EndRequest:
    """End ``mission_id`` because of ``drone_id``; ``sensor_type`` for a lost sensor."""

    drone_id: str
    mission_id: str
    cause: MissionEndCause
    detail: str
    at_ms: int
    sensor_type: str | None = None

    def to_fields(self) -> dict[str, str]:
        fields = {
            "droneId": self.drone_id,
            "missionId": self.mission_id,
            "cause": str(self.cause),
            "detail": self.detail,
            "atMs": str(self.at_ms),
        }
        if self.sensor_type is not None:
            fields["sensor"] = self.sensor_type
        return fields

    @classmethod
    def from_fields(cls, fields: Mapping[str, str]) -> EndRequest:
        """The request of one stream entry; :class:`MalformedEndRequest` when it is not one."""
        missing = [name for name in FIELDS if not isinstance(fields.get(name), str)]
        if missing:
            raise MalformedEndRequest(f"missing {', '.join(missing)} in {dict(fields)!r}"[:300])
        try:
            cause = MissionEndCause(fields["cause"])
        except ValueError:
            raise MalformedEndRequest(f"unknown cause {fields['cause']!r}"[:300]) from None
        if not fields["atMs"].isdigit():
            raise MalformedEndRequest(f"atMs must be milliseconds, not {fields['atMs']!r}"[:300])
        if not fields["droneId"]:
            raise MalformedEndRequest("empty droneId")
        return cls(
            fields["droneId"],
            fields["missionId"],
            cause,
            fields["detail"],
            int(fields["atMs"]),
            fields.get("sensor"),
        )


def from_event(event: MissionEndRequested | SensorLost) -> EndRequest | None:
    """The request an event makes, or None (a sensor lost by a drone no mission holds)."""
    if isinstance(event, MissionEndRequested):
        return EndRequest(event.drone_id, event.mission_id, event.cause, event.detail, event.at_ms)
    if event.mission_id is None:
        return None
    return EndRequest(
        event.drone_id,
        event.mission_id,
        MissionEndCause.SENSOR,
        f"{event.sensor_type} sensor lost",
        event.at_ms,
        event.sensor_type,
    )
