"""Upload-time checks: syntax errors and policy violations with line and column."""

from __future__ import annotations

import pytest

from missions.engine.api import SourceProblem, validate_source


def test_a_valid_mission_has_no_problem() -> None:
    assert validate_source("import math\nd = assign(ANY)\nlog(math.pi)\n") == []


def test_a_syntax_error_is_reported_with_line_and_column() -> None:
    assert validate_source("x = 1\ny = (2,\n") == [SourceProblem(2, 4, "'(' was never closed", "syntax")]


def test_errors_only_the_compiler_finds_are_syntax_errors_too() -> None:
    [problem] = validate_source("x = 1\nreturn x\n")
    assert (problem.line, problem.kind, problem.message) == (2, "syntax", "'return' outside function")


@pytest.mark.parametrize(
    ("source", "line", "column", "fragment"),
    [
        ("import os\n", 1, 0, 'importing "os" is not allowed'),
        ("x = 1\nfrom subprocess import run\n", 2, 0, 'importing "subprocess"'),
        ("from . import x\n", 1, 0, 'importing "."'),
        ("y = ().__class__\n", 1, 4, '"__class__" is an invalid attribute name'),
        ("__builtins__\n", 1, 0, '"__builtins__" is an invalid variable name'),
        ("def f():\n    yield 1\ng = f()\ng.gi_frame\n", 4, 0, '"gi_frame" is a restricted name'),
        ("exec('1')\n", 1, 0, "Exec calls are not allowed"),
        ("class A(metaclass=type):\n    pass\n", 1, 0, 'The keyword argument "metaclass" is not allowed'),
    ],
)
def test_a_policy_violation_is_a_security_problem_with_its_place(
    source: str, line: int, column: int, fragment: str
) -> None:
    problems = validate_source(source)
    assert problems, source
    assert (problems[0].line, problems[0].column, problems[0].kind) == (line, column, "security")
    assert fragment in problems[0].message


def test_every_violation_is_listed_in_source_order() -> None:
    problems = validate_source("import os\nx = 1\na._b = 2\nimport socket\n")
    assert [p.line for p in problems] == [1, 3, 4]


def test_oversized_and_nul_sources_are_refused() -> None:
    assert "longer than" in validate_source("#" * (600 * 1024))[0].message
    assert validate_source("x = 1\ny = '\0'\n")[0].line == 2
