"""The front-end's build step in ``./fleetdeck``: packages installed when the lock file changes,
a build when a source changes, nothing otherwise, and a one-line error without a usable Node.js.
Run on a copy of the script and of frontend/ with stand-ins for node and npm that record their
calls: the real npm and Vite are exercised by every ``./fleetdeck test`` and by the browser tests.
And the generated protocol types must match the Python declarations."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.support.fleet import ROOT
from tests.support.present import present

FAKE_NPM = """#!/bin/bash
echo "npm $*" >> "$NPM_LOG"
case "$1" in
    ci) mkdir -p node_modules ;;
    run) mkdir -p dist ;;
esac
"""
FAKE_NODE = """#!/bin/bash
[ "$1" = --version ] && { echo "v{version}"; exit 0; }
# The version check: node -e '<script>' exits 0 for a usable version.
[ "$1" = -e ] && exit {verdict}
exit 0
"""


def _tools(tmp: Path, node_version: str | None) -> Path:
    """A PATH with bash and the few commands the script uses, plus fake node/npm if asked."""
    bin_dir = tmp / "bin"
    bin_dir.mkdir()
    for tool in ("bash", "dirname", "cat", "sha256sum", "cut", "find", "sort", "xargs", "sed", "mkdir"):
        os.symlink(present(shutil.which(tool), tool), bin_dir / tool)
    if node_version is not None:
        usable = node_version.startswith(("20.19", "20.20", "22.12"))
        (bin_dir / "node").write_text(
            FAKE_NODE.replace("{version}", node_version).replace("{verdict}", "0" if usable else "1")
        )
        (bin_dir / "npm").write_text(FAKE_NPM)
        for name in ("node", "npm"):
            (bin_dir / name).chmod(0o755)
    return bin_dir


def _checkout(tmp: Path) -> Path:
    """The script and the front-end's sources, without node_modules/ and dist/."""
    root = tmp / "repo"
    root.mkdir()
    shutil.copy2(ROOT / "fleetdeck", root / "fleetdeck")
    shutil.copytree(
        ROOT / "frontend",
        root / "frontend",
        ignore=shutil.ignore_patterns("node_modules", "dist", "__pycache__"),
    )
    return root


def _build(root: Path, bin_dir: Path, log: Path) -> subprocess.CompletedProcess[str]:
    env = {"PATH": str(bin_dir), "NPM_LOG": str(log), "HOME": str(root)}
    return subprocess.run(
        [str(bin_dir / "bash"), str(root / "fleetdeck"), "build"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _calls(log: Path) -> list[str]:
    calls = log.read_text().splitlines() if log.exists() else []
    log.unlink(missing_ok=True)
    return calls


def test_the_front_end_is_installed_and_built_only_when_its_lock_or_sources_change(tmp_path: Path) -> None:
    root, bin_dir, log = _checkout(tmp_path), _tools(tmp_path, "20.20.2"), tmp_path / "npm.log"
    first = _build(root, bin_dir, log)
    assert first.returncode == 0, first.stderr
    assert _calls(log) == ["npm ci --no-audit --no-fund --loglevel=error", "npm run --silent build"]
    assert _build(root, bin_dir, log).returncode == 0
    assert _calls(log) == []  # nothing changed: nothing to do
    source = root / "frontend" / "src" / "main.ts"
    source.write_text(source.read_text() + "\n// changed\n")
    assert _build(root, bin_dir, log).returncode == 0
    assert _calls(log) == ["npm run --silent build"]
    lock = root / "frontend" / "package-lock.json"
    lock.write_text(lock.read_text().replace('"lockfileVersion": 3', '"lockfileVersion":  3'))
    assert _build(root, bin_dir, log).returncode == 0
    assert _calls(log) == ["npm ci --no-audit --no-fund --loglevel=error", "npm run --silent build"]


def test_without_node_the_build_stops_with_one_line_naming_what_to_install(tmp_path: Path) -> None:
    result = _build(_checkout(tmp_path), _tools(tmp_path, None), tmp_path / "npm.log")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Node.js 20.19 or newer" in lines[0] and "npm" in lines[0] and "install it" in lines[0]


def test_an_old_node_is_refused_naming_the_version_found(tmp_path: Path) -> None:
    log = tmp_path / "npm.log"
    result = _build(_checkout(tmp_path), _tools(tmp_path, "18.19.0"), log)
    assert result.returncode == 1
    assert result.stderr.strip() == (
        "fleetdeck: the front-end needs Node.js 20.19 or newer (22.12+ on the 22 line) with npm; "
        "found Node.js v18.19.0"
    )
    assert _calls(log) == []


def test_the_generated_protocol_types_match_the_python_declarations() -> None:
    result = subprocess.run(
        [sys.executable, "frontend/codegen/protocol.py", "--check"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
