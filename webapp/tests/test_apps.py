from __future__ import annotations

from django.conf import settings


def test_the_asgi_application_routes_http_and_websockets() -> None:
    from channels.routing import ProtocolTypeRouter

    from webapp.asgi import application

    assert isinstance(application, ProtocolTypeRouter)
    assert set(application.application_mapping) == {"http", "websocket"}


def test_the_celery_app_uses_the_redis_broker_from_settings() -> None:
    from webapp.celery import app

    assert app.conf.broker_url == settings.CELERY_BROKER_URL
    assert app.conf.broker_url.startswith("redis://")
