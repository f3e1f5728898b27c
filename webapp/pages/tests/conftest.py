"""A front-end build of our own for the page tests: a manifest naming made-up hashed files, so
the tests check what the pages emit without depending on (or waiting for) npm."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

MANIFEST = {
    "src/main.ts": {
        "file": "assets/main-AAAAaaaa.js",
        "isEntry": True,
        "css": ["assets/main-BBBBbbbb.css"],
        "dynamicImports": ["src/pages/fleet/index.ts"],
    },
    "src/pages/fleet/index.ts": {
        "file": "assets/fleet-CCCCcccc.js",
        "isDynamicEntry": True,
        "imports": ["_shared-DDDDdddd.js"],
        "css": ["assets/fleet-EEEEeeee.css"],
    },
    "_shared-DDDDdddd.js": {"file": "assets/shared-DDDDdddd.js", "css": ["assets/shared-FFFFffff.css"]},
}


@pytest.fixture
def dist(tmp_path: Path, settings: Any) -> Path:
    root = tmp_path / "dist"
    (root / ".vite").mkdir(parents=True)
    (root / ".vite" / "manifest.json").write_text(json.dumps(MANIFEST))
    settings.FLEETDECK_FRONTEND_DIST = root
    return root


@pytest.fixture(autouse=True)
def fast_password_hasher(settings: Any) -> None:
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
