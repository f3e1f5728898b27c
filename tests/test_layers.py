"""The import graph keeps its layers: no module imports a layer above its own.

``agent`` runs on the drone and knows nothing of the ground; ``fleet`` is the ground's drone side,
below the Django project ``webapp`` that serves it; ``fleet/domain`` holds the rules and imports no
framework, so they are tested in milliseconds and any layer may use them. Every import counts, a
lazy one inside a function too. Test modules may use the whole stack and are not checked.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

_FRAMEWORKS = ("django", "rest_framework", "channels", "celery", "redis", "rclpy", "drf_spectacular")
_GROUND = ("fleet", "webapp", "missions", "plugins", "accounts")


@dataclass(frozen=True)
class Rule:
    package: str  # a directory under the repository root
    forbidden: tuple[str, ...]  # top-level packages it must not import
    why: str


RULES = (
    Rule("fleet", ("webapp",), "fleet is below the Django project webapp"),
    Rule("fleet/domain", (*_FRAMEWORKS, "webapp"), "fleet/domain is framework-free"),
    Rule(
        "agent",
        (*_GROUND, "django", "rest_framework", "channels", "celery", "redis"),
        "the agent runs on the drone",
    ),
)


def imported_modules(source: str) -> Iterator[tuple[int, str]]:
    """Line and absolute name of every import in ``source`` (relative imports stay in their
    package, so they are skipped)."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def _is_test_module(path: Path, package_dir: Path) -> bool:
    parts = path.relative_to(package_dir).parts
    return "tests" in parts or path.name.startswith("test_") or path.name == "conftest.py"


def violations(rule: Rule, root: Path = ROOT) -> list[str]:
    """``path:line imports name`` for every forbidden import in the rule's package."""
    package_dir = root / rule.package
    found = []
    for path in sorted(package_dir.rglob("*.py")):
        if _is_test_module(path, package_dir):
            continue
        for line, name in imported_modules(path.read_text(encoding="utf-8")):
            if name.split(".")[0] in rule.forbidden:
                found.append(f"{path.relative_to(root)}:{line} imports {name}")
    return found


@pytest.mark.parametrize("rule", RULES, ids=lambda r: r.package)
def test_no_module_imports_a_layer_above_its_own(rule: Rule) -> None:
    assert (ROOT / rule.package).is_dir(), f"{rule.package} is not a directory any more: update RULES"
    assert violations(rule) == [], f"{rule.why}: {violations(rule)}"


def test_the_check_finds_every_kind_of_import(tmp_path: Path) -> None:
    package = tmp_path / "fleet"
    (package / "tests").mkdir(parents=True)
    (package / "good.py").write_text("import json\nfrom . import sibling\nfrom fleet.domain import env\n")
    (package / "bad.py").write_text(
        "import webapp.settings\nfrom webapp import env\n\ndef later():\n    from webapp.env import env_int\n"
    )
    (package / "tests" / "test_x.py").write_text("import webapp\n")  # tests may use the whole stack
    assert violations(RULES[0], tmp_path) == [
        "fleet/bad.py:1 imports webapp.settings",
        "fleet/bad.py:2 imports webapp",
        "fleet/bad.py:5 imports webapp.env",
    ]
