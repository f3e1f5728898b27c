"""ASGI entry point: HTTP goes to Django, websockets to the Channels routes the apps declare, behind
an Origin check (fleet.live.origin) and the session middleware (the consumers read the session's
user themselves, with its role: fleet.live.auth), with back-pressure from the server's socket
(fleet.live.flow). daphne's own error answers are JSON (webapp.daphne_errors)."""

from __future__ import annotations

import os

from django.core.asgi import get_asgi_application

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")

# Django must be set up before anything imports models (consumers do), hence this order.
django_asgi_app = get_asgi_application()

from channels.routing import ProtocolTypeRouter, URLRouter  # noqa: E402
from channels.sessions import SessionMiddlewareStack  # noqa: E402

from fleet.live.flow import ServerWriteFlow  # noqa: E402
from fleet.live.origin import BrowserOriginValidator  # noqa: E402
from fleet.runtime import calm_gc  # noqa: E402
from webapp import daphne_errors  # noqa: E402
from webapp.routing import websocket_urlpatterns  # noqa: E402

daphne_errors.install()

application = ProtocolTypeRouter(
    {
        "http": django_asgi_app,
        "websocket": ServerWriteFlow(
            # The stubs' route type (_ExtendedURLPattern) exists only for type checking.
            BrowserOriginValidator(SessionMiddlewareStack(URLRouter(websocket_urlpatterns)))  # type: ignore[arg-type]
        ),
    }
)

# Start-up is over once the application is built: the collector's one long pass happens here, not
# when the first websocket arrives (measured: 0.7 s on a busy host, before that client's snapshot).
calm_gc()
