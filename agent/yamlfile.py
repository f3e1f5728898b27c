"""Read a YAML configuration file with one-line errors that name the file (and line).

Every configuration of the drone side (agent, simulator, sensor, fleet launcher) is a YAML file whose
problems must stop the program with one line an operator can act on; this is the one place that turns
an unreadable file or a YAML syntax error into such a line. The caller's schema checks the content.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: str | Path, error: type[Exception]) -> Any:
    """The parsed content of ``path``; raises ``error("FILE: why")`` when it cannot be read or parsed."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise error(f"{source}: cannot read the file: {reason}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise error(f"{source}: invalid YAML{where}: {problem}") from None
