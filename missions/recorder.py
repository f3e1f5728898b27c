"""The engine's :class:`~missions.engine.api.Recorder` for one mission: its record in the database
and its live events, through the process's :class:`~missions.writer.RecordWriter`."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from agent.protocol import now_ms
from missions.engine.api import Cause, MissionStatus, Outcome
from missions.writer import RecordWriter, Update


def from_ms(at_ms: int) -> datetime:
    return datetime.fromtimestamp(at_ms / 1000, tz=UTC)


def final_update(mission_id: str, outcome: Outcome, at_ms: int) -> Update:
    """The end of a running mission (never of one already ended, say by the reaper)."""
    return Update(
        mission_id,
        {
            "status": outcome.status.value,
            "cause": outcome.cause.value,
            "detail": outcome.detail or "",
            "line": outcome.line,
            "ended_at": from_ms(at_ms),
            "paused": False,
            "active_drones": [],
        },
        event=(
            "status",
            {
                "atMs": at_ms,
                "status": outcome.status.value,
                "cause": outcome.cause.value,
                "detail": outcome.detail,
                "line": outcome.line,
            },
        ),
        when_status=MissionStatus.RUNNING.value,
    )


class MissionRecorder:
    def __init__(self, mission_id: str, writer: RecordWriter):
        self.mission_id = mission_id
        self._writer = writer
        self._used: set[str] = set()

    def status(
        self,
        status: MissionStatus,
        *,
        at_ms: int,
        cause: Cause | None = None,
        detail: str | None = None,
        line: int | None = None,
    ) -> None:
        if status is MissionStatus.RUNNING:
            event = {"atMs": at_ms, "status": status.value, "cause": None, "detail": None, "line": None}
            self._writer.update(
                Update(
                    self.mission_id,
                    {"started_at": from_ms(at_ms)},
                    event=("status", event),
                    when_status=MissionStatus.RUNNING.value,
                )
            )
            return
        outcome = Outcome(status, cause or Cause.UNEXPECTED, detail, line)
        self._writer.update(final_update(self.mission_id, outcome, at_ms))

    def log(self, text: str, *, at_ms: int, subroutine: str) -> None:
        self._writer.log(self.mission_id, at_ms, subroutine, text)

    def trace(self, *, at_ms: int, line: int, subroutine: str, block_id: str | None) -> None:
        self._writer.trace(self.mission_id, at_ms, line, subroutine, block_id)

    def drones(self, *, active: list[str], used: list[str]) -> None:
        new = tuple(d for d in used if d not in self._used)
        self._used.update(new)
        at_ms = now_ms()
        self._writer.update(
            Update(
                self.mission_id,
                {"active_drones": list(active)},
                event=("drones", {"atMs": at_ms, "active": list(active), "used": list(used)}),
                drones=new,
            )
        )

    def plugins(self, plugins: list[dict[str, Any]]) -> None:
        at_ms = now_ms()
        self._writer.update(
            Update(
                self.mission_id,
                {"plugins": list(plugins)},
                event=("plugins", {"atMs": at_ms, "plugins": list(plugins)}),
            )
        )
