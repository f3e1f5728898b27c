"""WSGI entry point, for web processes that serve only HTTP (the REST API, pages) while daphne
serves the websockets (docs/deployment.md).

Under ASGI every Django request pays for its thread hand-offs: ``GET /healthz`` takes ~3.1 ms
through daphne against ~0.6 ms through gunicorn's threaded WSGI worker on this machine, and a
command's ``POST`` competes for the GIL with the websocket fan-out of the same process. Serving
the API from WSGI processes takes both off the command path.
"""

from __future__ import annotations

import os

from django.core.wsgi import get_wsgi_application

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "webapp.settings")

application = get_wsgi_application()
