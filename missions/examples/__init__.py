"""Example missions, each a script of the mission language (docs/missions-dsl.md) to upload as it
is: see README.md in this directory. Their parameters are the UPPER_CASE assignments at the top
of each file; :func:`source` gives a script with some of them set otherwise."""

from __future__ import annotations

import re
from pathlib import Path

DIRECTORY = Path(__file__).resolve().parent


def names() -> list[str]:
    """The examples, by file name without ``.py``."""
    return sorted(p.stem for p in DIRECTORY.glob("*.py") if not p.name.startswith("_"))


def source(name: str, **params: str) -> str:
    """The source of example ``name`` with each parameter of ``params`` set to the given mission
    expression (``source("mapping", WIDTH="40 * m")``); a name or parameter the example does not
    have raises ``ValueError`` naming it."""
    if name not in names():
        raise ValueError(f"no example mission {name!r} (there are {', '.join(names())})")
    text = (DIRECTORY / f"{name}.py").read_text(encoding="utf-8")
    for param, value in params.items():
        line = re.compile(rf"^{re.escape(param)} = .*$", re.MULTILINE)
        if not param.isupper() or len(line.findall(text)) != 1:
            raise ValueError(f"example mission {name!r} has no parameter {param!r}")
        assignment = f"{param} = {value}"
        text = line.sub(lambda _match: assignment, text)  # noqa: B023 -- called here, in this iteration
    return text
