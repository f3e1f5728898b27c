"""Django settings are read at import: tests check them in a fresh interpreter, with an environment
they control."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run_with_settings(
    code: str,
    tmp_path: Path,
    env: Mapping[str, str],
    *,
    inherit: Callable[[str], bool],
    timeout_s: float = 60,
) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a new Python with ``webapp.settings``, this process's environment (only the
    variables ``inherit`` accepts) plus ``env``, and ``FLEETDECK_VAR_DIR`` under ``tmp_path``."""
    base = {k: v for k, v in os.environ.items() if inherit(k)}
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**base, "DJANGO_SETTINGS_MODULE": "webapp.settings", "FLEETDECK_VAR_DIR": str(tmp_path), **env},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
