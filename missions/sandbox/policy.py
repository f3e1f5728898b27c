"""What mission code may be: RestrictedPython's policy, our import allow-list, and the trace hooks.

:func:`validate` lists every problem of a source (syntax errors and policy violations, each with its
line and column) without running anything; :func:`compile_mission` turns a valid source into the code
object the sandbox runs. The policy rewrites attribute, item and write access into calls of guard
functions the sandbox provides (``_getattr_``, ``_getitem_``, ``_write_`` …), forbids names and
attributes starting with ``_`` and every ``exec``/``eval``, and here additionally allows only the
modules of :data:`ALLOWED_MODULES` to be imported. Every statement is prefixed with
``_trace_(line)``: the sandbox records the trace and checks for a stop request there.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from types import CodeType
from typing import Literal

from RestrictedPython import RestrictingNodeTransformer

#: Modules mission code may import (the sandbox hands out a filtered view of each).
ALLOWED_MODULES = frozenset({"math", "random", "statistics"})
#: The file name mission code is compiled under: tracebacks name it, and the sandbox finds the
#: failing line of the mission (not of the DSL) by it.
FILENAME = "<mission>"
#: Longest source accepted, in characters.
MAX_SOURCE_CHARS = 512 * 1024
TRACE_HOOK = "_trace_"


@dataclass(frozen=True)
class SourceProblem:
    """Why a source is refused: where (1-based line, 0-based column, as Python reports them) and
    what. ``kind`` is ``syntax`` for code Python cannot parse, ``security`` for code the sandbox's
    policy forbids (a name or attribute starting with ``_``, an import outside the allow-list …)."""

    line: int
    column: int
    message: str
    kind: Literal["syntax", "security"] = "syntax"

    def __str__(self) -> str:
        return f"line {self.line}, column {self.column}: {self.message}"


class MissionSourceError(ValueError):
    """A source that does not compile under the policy; ``problems`` says where and why."""

    def __init__(self, problems: list[SourceProblem]):
        self.problems = problems
        super().__init__("; ".join(str(p) for p in problems))


class _Policy(RestrictingNodeTransformer):
    """RestrictedPython's checks with positions kept, plus the import allow-list."""

    def __init__(self) -> None:
        super().__init__()
        self.problems: list[SourceProblem] = []

    def error(self, node: ast.AST, info: str) -> None:
        super().error(node, info)
        self.problems.append(
            SourceProblem(getattr(node, "lineno", 1), getattr(node, "col_offset", 0), info, "security")
        )

    def visit_Import(self, node: ast.Import) -> ast.AST | Iterable[ast.AST] | None:
        for alias in node.names:
            self._check_module(node, alias.name)
        return super().visit_Import(node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> ast.AST | Iterable[ast.AST] | None:
        self._check_module(node, "." * node.level + (node.module or ""))
        return super().visit_ImportFrom(node)

    def _check_module(self, node: ast.AST, name: str) -> None:
        if name not in ALLOWED_MODULES:
            allowed = ", ".join(sorted(ALLOWED_MODULES))
            self.error(node, f'importing "{name}" is not allowed (missions may import {allowed})')


class _TraceHooks(ast.NodeTransformer):
    """Put ``_trace_(line)`` before every statement, in every block."""

    _BLOCKS = ("body", "orelse", "finalbody")

    def generic_visit(self, node: ast.AST) -> ast.AST:
        super().generic_visit(node)
        for name in self._BLOCKS:
            block = getattr(node, name, None)
            if isinstance(block, list) and block and isinstance(block[0], ast.stmt):
                # Statements RestrictedPython inserts (the print collector) sit at line 0: no hook.
                setattr(node, name, [s for stmt in block for s in self._hooked(stmt)])
        return node

    def _hooked(self, stmt: ast.stmt) -> list[ast.stmt]:
        return [self._hook(stmt), stmt] if stmt.lineno > 0 else [stmt]

    @staticmethod
    def _hook(stmt: ast.stmt) -> ast.stmt:
        call = ast.Expr(ast.Call(ast.Name(TRACE_HOOK, ast.Load()), [ast.Constant(stmt.lineno)], []))
        return ast.copy_location(ast.fix_missing_locations(ast.copy_location(call, stmt)), stmt)


def _syntax_problem(exc: SyntaxError) -> SourceProblem:
    column = max(0, (exc.offset or 1) - 1)
    return SourceProblem(exc.lineno or 1, column, exc.msg or "invalid syntax", "syntax")


def _transform(source: str) -> tuple[ast.Module | None, list[SourceProblem]]:
    if not isinstance(source, str):
        return None, [SourceProblem(1, 0, f"the source must be text, not {type(source).__name__}")]
    if len(source) > MAX_SOURCE_CHARS:
        return None, [SourceProblem(1, 0, f"the source is longer than {MAX_SOURCE_CHARS} characters")]
    if "\0" in source:
        line = source.count("\n", 0, source.index("\0")) + 1
        return None, [SourceProblem(line, 0, "the source contains a NUL character")]
    try:
        tree = ast.parse(source, FILENAME)
    except SyntaxError as exc:
        return None, [_syntax_problem(exc)]
    policy = _Policy()
    tree = policy.visit(tree)
    problems = sorted(policy.problems, key=lambda p: (p.line, p.column))
    return (None if problems else tree), problems


def validate(source: str) -> list[SourceProblem]:
    """Every problem of ``source``: one syntax error, or every policy violation, in source order."""
    tree, problems = _transform(source)
    if tree is None:
        return problems
    try:  # some errors only the compiler finds ("return" outside a function …)
        compile(tree, FILENAME, "exec", dont_inherit=True)
    except SyntaxError as exc:
        return [_syntax_problem(exc)]
    return []


def compile_mission(source: str) -> CodeType:
    """The code object of a valid mission, with its trace hooks; raises :class:`MissionSourceError`."""
    tree, problems = _transform(source)
    if tree is None:
        raise MissionSourceError(problems)
    tree = ast.fix_missing_locations(_TraceHooks().visit(tree))
    try:
        return compile(tree, FILENAME, "exec", dont_inherit=True)
    except SyntaxError as exc:
        raise MissionSourceError([_syntax_problem(exc)]) from None
