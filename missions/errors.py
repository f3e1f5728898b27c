"""The typed errors of the mission application, each with a stable ``code`` and the HTTP status the
API answers with (mapped in one place, ``fleet/api/exceptions.py``)."""

from __future__ import annotations

from typing import Any, ClassVar


class MissionError(Exception):
    code: ClassVar[str] = "mission_error"
    http_status: ClassVar[int] = 400

    def __init__(self, detail: str, **data: Any):
        self.detail = detail
        self.data = data
        super().__init__(detail)

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "detail": self.detail, **self.data}


class InvalidMission(MissionError):
    """A launch request with a bad field; ``errors`` names each (``{"on_end": ["..."]}``)."""

    code = "invalid"

    def __init__(self, errors: dict[str, list[str]]):
        summary = "; ".join(f"{name}: {', '.join(messages)}" for name, messages in errors.items())
        super().__init__(summary, errors=errors)


class InvalidSource(MissionError):
    """The source does not compile under the sandbox's policy; ``problems`` gives each one's line
    and column (1-based line, 0-based column, as Python reports them)."""

    code = "invalid_source"

    def __init__(self, problems: list[dict[str, Any]]):
        where = "; ".join(f"line {p['line']}, column {p['column']}: {p['message']}" for p in problems)
        super().__init__(f"the mission does not compile: {where}", problems=problems)


class MissionNotFound(MissionError):
    code = "mission_not_found"
    http_status = 404


class MissionConflict(MissionError):
    """The mission is not in a state the request applies to (``status`` says which it is in)."""

    code = "mission_conflict"
    http_status = 409


class MissionEnded(MissionConflict):
    code = "mission_ended"


class MissionNotRunning(MissionConflict):
    code = "mission_not_running"
