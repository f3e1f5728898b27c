"""The built front-end in the pages: ``{% frontend_assets page %}`` writes the <link> and
<script> tags of the entry module and of the page's own module, with the content-hashed names
Vite recorded in ``frontend/dist/.vite/manifest.json``. A template tag library registered as a
builtin (``TEMPLATES["OPTIONS"]["builtins"]``).

The manifest is read again when its file changes (a rebuild while the server runs). Without a
build the tag raises :class:`FrontendNotBuilt`, which says how to build it.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from django import template
from django.conf import settings
from django.core.exceptions import ImproperlyConfigured
from django.templatetags.static import static
from django.utils.html import format_html, format_html_join
from django.utils.safestring import SafeString

register = template.Library()

ENTRY = "src/main.ts"
MANIFEST = Path(".vite") / "manifest.json"
BUILD_HINT = "run ./fleetdeck run (or: npm --prefix frontend ci && npm --prefix frontend run build)"


class FrontendNotBuilt(ImproperlyConfigured):
    """There is no front-end build, or it is not one this code can use."""


@dataclass(frozen=True)
class Assets:
    """What a page needs, in loading order: style sheets, modules to preload, the entry script."""

    styles: tuple[str, ...]
    preloads: tuple[str, ...]
    script: str


def page_module(page: str) -> str:
    """The source of a page's module in the manifest (frontend/src/pages/<page>/index.ts)."""
    return f"src/pages/{page}/index.ts"


class Manifest:
    """The manifest of one build directory, reloaded when the file changes."""

    def __init__(self, dist: Path):
        self.path = dist / MANIFEST
        self._lock = threading.Lock()
        self._stamp: tuple[int, int] | None = None
        self._chunks: dict[str, Any] = {}

    def chunks(self) -> dict[str, Any]:
        try:
            stat = self.path.stat()
        except FileNotFoundError:
            raise FrontendNotBuilt(
                f"the front-end is not built ({self.path} is missing): {BUILD_HINT}"
            ) from None
        stamp = (stat.st_mtime_ns, stat.st_size)
        with self._lock:
            if stamp != self._stamp:
                try:
                    chunks = json.loads(self.path.read_text())
                except (OSError, ValueError) as exc:
                    raise FrontendNotBuilt(f"{self.path} cannot be read ({exc}): {BUILD_HINT}") from None
                if not isinstance(chunks, dict) or ENTRY not in chunks:
                    raise FrontendNotBuilt(f"{self.path} has no entry {ENTRY!r}: {BUILD_HINT}")
                self._chunks, self._stamp = chunks, stamp
            return self._chunks

    def assets(self, page: str | None) -> Assets:
        chunks = self.chunks()
        styles: list[str] = []
        preloads: list[str] = []
        seen: set[str] = set()

        def visit(name: str, preload: bool) -> None:
            if name in seen or name not in chunks:
                return
            seen.add(name)
            chunk = chunks[name]
            for imported in chunk.get("imports", []):
                visit(imported, True)
            styles.extend(css for css in chunk.get("css", []) if css not in styles)
            if preload:
                preloads.append(chunk["file"])

        visit(ENTRY, False)
        if page is not None:
            visit(page_module(page), True)
        return Assets(tuple(styles), tuple(preloads), chunks[ENTRY]["file"])


_manifests: dict[Path, Manifest] = {}
_manifests_lock = threading.Lock()


def manifest() -> Manifest:
    dist = Path(settings.FLEETDECK_FRONTEND_DIST)
    with _manifests_lock:
        if dist not in _manifests:
            _manifests[dist] = Manifest(dist)
        return _manifests[dist]


@register.simple_tag
def frontend_assets(page: str | None = None) -> SafeString:
    """The tags that load the front-end on a page (``page``: its module, e.g. "fleet")."""
    assets = manifest().assets(page or None)
    return SafeString(
        format_html_join("", '<link rel="stylesheet" href="{}">', ((static(f),) for f in assets.styles))
        + format_html_join(
            "", '<link rel="modulepreload" href="{}">', ((static(f),) for f in assets.preloads)
        )
        + format_html('<script type="module" src="{}"></script>', static(assets.script))
    )
