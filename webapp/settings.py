"""Django settings for Fleetdeck, read from the environment through the strict parsers of
:mod:`webapp.env`: the defaults run on a laptop (SQLite, DEBUG, a private Redis exported by
``./fleetdeck run``), and a deployment sets ``SECRET_KEY``, ``DATABASE_URL`` and ``REDIS_URL``.
"""

from __future__ import annotations

import re
from datetime import timedelta
from pathlib import Path
from typing import Any

import dj_database_url
from django.core.exceptions import ImproperlyConfigured

from webapp.env import env_bool, env_float, env_int, env_list, env_parsed, env_str
from webapp.pages import settings as pages_env
from webapp.private_files import NotPrivate, private_sqlite

BASE_DIR = Path(__file__).resolve().parent.parent
VAR_DIR = Path(env_str("FLEETDECK_VAR_DIR", str(BASE_DIR / "var")))

DEBUG = env_bool("DEBUG", True)

_DEV_SECRET_KEY = "dev-only-insecure-key-never-use-in-production"  # used only when DEBUG is on
SECRET_KEY = env_str("SECRET_KEY", _DEV_SECRET_KEY if DEBUG else "")
if not SECRET_KEY:
    raise ImproperlyConfigured("environment variable SECRET_KEY must be set when DEBUG is off")

ALLOWED_HOSTS = env_list("ALLOWED_HOSTS", ["localhost", "127.0.0.1", "[::1]"] if DEBUG else [])
CSRF_TRUSTED_ORIGINS = env_list("CSRF_TRUSTED_ORIGINS", [])

INSTALLED_APPS = [
    "daphne",  # first, so that runserver serves ASGI (websockets) too
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "django.contrib.staticfiles",
    "rest_framework",
    "drf_spectacular",
    "channels",
    "fleet",
    "missions",
    "accounts",
    "axes",  # login lockout: see the security block below
]

MIDDLEWARE = [
    "fleet.api.middleware.ApiErrorMiddleware",  # first: JSON for every error under /api/
    "django.middleware.security.SecurityMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
    "axes.middleware.AxesMiddleware",  # last, as axes asks: turns a lockout into its page
]

ROOT_URLCONF = "webapp.urls"
ASGI_APPLICATION = "webapp.asgi.application"

TEMPLATES: list[dict[str, Any]] = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
            ],
        },
    },
]

# SQLite by default so a fresh checkout just works; PostgreSQL (or any backend) via DATABASE_URL.
_DEFAULT_DATABASE_URL = f"sqlite:///{VAR_DIR / 'db.sqlite3'}"
_database_url = env_str("DATABASE_URL", _DEFAULT_DATABASE_URL)
try:
    DATABASES = {
        "default": dj_database_url.parse(
            _database_url, conn_max_age=env_int("DATABASE_CONN_MAX_AGE", 0, minimum=0)
        )
    }
except ValueError as exc:
    raise ImproperlyConfigured(f"environment variable DATABASE_URL is not a database URL: {exc}") from None
# Web processes serve Django under ASGI, where each request runs in a thread of its own: a
# persistent connection (DATABASE_CONN_MAX_AGE) would be one per thread and never reused. Django's
# answer is the PostgreSQL backend's pool (psycopg_pool), shared by the threads of a process.
if env_bool("DATABASE_POOL", False):
    if DATABASES["default"]["ENGINE"] != "django.db.backends.postgresql":
        raise ImproperlyConfigured("environment variable DATABASE_POOL needs a PostgreSQL DATABASE_URL")
    if DATABASES["default"]["CONN_MAX_AGE"] != 0:
        raise ImproperlyConfigured(
            "environment variables DATABASE_POOL and DATABASE_CONN_MAX_AGE exclude each other: "
            "a pooled connection goes back to the pool after each request"
        )
    DATABASES["default"].setdefault("OPTIONS", {})["pool"] = {
        "min_size": 1,
        "max_size": env_int("DATABASE_POOL_MAX_SIZE", 10, minimum=1),
    }
if DATABASES["default"]["ENGINE"] == "django.db.backends.sqlite3":
    # The database holds sessions, password hashes and token digests: var/ 0700, the file 0600.
    _sqlite_name = str(DATABASES["default"]["NAME"])
    if _sqlite_name not in ("", ":memory:") and not _sqlite_name.startswith("file:"):
        try:
            private_sqlite(Path(_sqlite_name), VAR_DIR)
        except NotPrivate as exc:
            raise ImproperlyConfigured(str(exc)) from None
    # The bridge writes the event log and telemetry history every few hundred ms while the web
    # process writes too (sessions, tokens, accounts). A deferred transaction that reads and then
    # writes fails at once with "database is locked" when another process writes meanwhile (SQLite
    # skips the busy wait to avoid a deadlock): take the write lock at BEGIN and wait for it, and
    # use WAL so that readers never wait for the bridge's batches.
    DATABASES["default"].setdefault("OPTIONS", {})
    DATABASES["default"]["OPTIONS"].setdefault("transaction_mode", "IMMEDIATE")
    DATABASES["default"]["OPTIONS"].setdefault("timeout", 20)
    DATABASES["default"]["OPTIONS"].setdefault("init_command", "PRAGMA journal_mode=WAL;")

DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

AUTH_PASSWORD_VALIDATORS = [
    {"NAME": "django.contrib.auth.password_validation.UserAttributeSimilarityValidator"},
    {"NAME": "django.contrib.auth.password_validation.MinimumLengthValidator"},
    {"NAME": "django.contrib.auth.password_validation.CommonPasswordValidator"},
    {"NAME": "django.contrib.auth.password_validation.NumericPasswordValidator"},
]

LANGUAGE_CODE = "en-us"
TIME_ZONE = env_str("TIME_ZONE", "UTC")
USE_I18N = True
USE_TZ = True

STATIC_URL = "static/"
STATIC_ROOT = BASE_DIR / "staticfiles"

# -- Browser pages (webapp/pages, webapp/templates, frontend/) --------------------------------
# The front-end build (frontend/dist, content-hashed names) is served by ServeStatic, the ASGI
# version of WhiteNoise, straight from the finders (no collectstatic step); the pages' templates
# load it through the manifest (webapp/pages/assets.py).
FLEETDECK_FRONTEND_DIST = Path(env_str("FLEETDECK_FRONTEND_DIST", str(BASE_DIR / "frontend" / "dist")))
STATICFILES_DIRS = [FLEETDECK_FRONTEND_DIST]
INSTALLED_APPS.append("servestatic")
# The API docs page (/api/docs) with Swagger UI from this server too, not from a CDN.
INSTALLED_APPS.append("drf_spectacular_sidecar")
MIDDLEWARE.insert(
    MIDDLEWARE.index("django.middleware.security.SecurityMiddleware") + 1,
    "servestatic.middleware.ServeStaticMiddleware",
)
SERVESTATIC_USE_FINDERS = True
SERVESTATIC_ADD_HEADERS_FUNCTION = pages_env.cache_headers
TEMPLATES[0]["DIRS"].append(BASE_DIR / "webapp" / "templates")
TEMPLATES[0]["OPTIONS"]["builtins"] = ["webapp.pages.assets"]
TEMPLATES[0]["OPTIONS"]["context_processors"].append("webapp.pages.context.user_role")
LOGIN_URL = "login"
LOGIN_REDIRECT_URL = "fleet"
LOGOUT_REDIRECT_URL = "login"
# The map: an XYZ tile URL (OpenStreetMap by default; "none" for the coordinate grid only), or a
# local tile folder for the field (FLEETDECK_TILES_DIR, <z>/<x>/<y>.png, served at /tiles/).
FLEETDECK_TILES_DIR = env_parsed(pages_env.env_directory, "FLEETDECK_TILES_DIR")
FLEETDECK_TILE_URL = env_parsed(
    pages_env.env_tile_url,
    "FLEETDECK_TILE_URL",
    pages_env.OSM_TILE_URL if FLEETDECK_TILES_DIR is None else pages_env.LOCAL_TILE_URL,
)
FLEETDECK_TILE_ATTRIBUTION = env_str(
    "FLEETDECK_TILE_ATTRIBUTION",
    pages_env.OSM_ATTRIBUTION if FLEETDECK_TILE_URL == pages_env.OSM_TILE_URL else "",
)
FLEETDECK_TILE_MAX_ZOOM = env_int("FLEETDECK_TILE_MAX_ZOOM", 19, minimum=1, maximum=24)
#: Where the ground station stands ("lat,lon[,alt]"), drawn on the map; unset: not drawn.
FLEETDECK_GROUND_POSITION = env_parsed(pages_env.env_position, "FLEETDECK_GROUND_POSITION")
#: How much of each drone's track the fleet map keeps (minutes).
FLEETDECK_TRAIL_MINUTES = env_float("FLEETDECK_TRAIL_MINUTES", 5.0, minimum=0.1, maximum=120.0)

# Redis: live state, the channel layer and the Celery broker. `./fleetdeck run` and the test
# fixtures export REDIS_URL (a private server from webapp.redis_server unless one is given).
REDIS_URL = env_str("REDIS_URL", "redis://127.0.0.1:6379/0")

CHANNEL_LAYERS = {
    "default": {
        "BACKEND": "channels_redis.core.RedisChannelLayer",
        "CONFIG": {"hosts": [REDIS_URL]},
    },
}

# Live push (fleet.live): per websocket client, at most FLEETDECK_WS_MAX_RATE_HZ telemetry frames a
# second per drone, batches at least FLEETDECK_WS_MIN_GAP_MS apart, at most FLEETDECK_WS_MAX_BACKLOG
# telemetry frames waiting (then the oldest is dropped and counted) and FLEETDECK_WS_MAX_EVENTS
# events waiting (then the client is disconnected with 4008: events are never dropped).
# The rate's default stays above the telemetry rates drones usually send (agent default 1 Hz, the
# benchmarks' 5 Hz): a limit equal to a drone's own rate turns every late delivery into lasting
# delay for that drone, since its bucket never refills faster than the drone spends it
# (bench/bench_ground.py, 1000 drones at 5 Hz: p50 130 ms with a 5 Hz limit, 18 ms with 10 Hz).
FLEETDECK_WS_MAX_RATE_HZ = env_float("FLEETDECK_WS_MAX_RATE_HZ", 10.0, minimum=0.1, maximum=100.0)
FLEETDECK_WS_MIN_GAP_MS = env_float("FLEETDECK_WS_MIN_GAP_MS", 20.0, minimum=0.0, maximum=10_000.0)
FLEETDECK_WS_MAX_BACKLOG = env_int("FLEETDECK_WS_MAX_BACKLOG", 50, minimum=1)
FLEETDECK_WS_MAX_EVENTS = env_int("FLEETDECK_WS_MAX_EVENTS", 10_000, minimum=1)
# A client whose next frame the server has not taken for this long (its buffer for the client full:
# the client reads nothing) is disconnected with 4008, so that it reconnects instead of staying
# connected and blind: while its sender waits it is told nothing, not even what it loses.
FLEETDECK_WS_SEND_STALL_S = env_float("FLEETDECK_WS_SEND_STALL_S", 10.0, minimum=0.1, maximum=3600.0)
# How often an open websocket's access is checked again (fleet/live/auth.py: reauthorise): at most
# this long does a revoked token, deactivated user or withdrawn role keep the live stream.
FLEETDECK_WS_AUTH_RECHECK_S = env_float("FLEETDECK_WS_AUTH_RECHECK_S", 30.0, minimum=0.1, maximum=3600.0)

CELERY_BROKER_URL = env_str("CELERY_BROKER_URL", REDIS_URL)
CELERY_RESULT_BACKEND = env_str("CELERY_RESULT_BACKEND", REDIS_URL)
CELERY_TASK_ACKS_LATE = True
CELERY_WORKER_PREFETCH_MULTIPLIER = 1
CELERY_BROKER_CONNECTION_RETRY_ON_STARTUP = True
# The beat schedule (webapp/celery.py) keeps its state in var/, not in the worker's directory.
CELERY_BEAT_SCHEDULE_FILENAME = str(VAR_DIR / "celerybeat-schedule")
CELERY_BEAT_SCHEDULER = "webapp.beat:PrivateScheduler"

# Missions (missions/, docs/missions.md). A running mission's worker refreshes its heartbeat every
# second; a mission whose heartbeat is older than FLEETDECK_MISSION_HEARTBEAT_TTL_S is ended
# failed/unexpected by the reaper, which beat runs every FLEETDECK_MISSION_REAP_PERIOD_S. A mission
# handed to the broker that no worker has claimed after FLEETDECK_MISSION_REQUEUE_S is handed again
# (a message lost with a worker or a flushed broker; a second delivery does nothing).
FLEETDECK_MISSION_HEARTBEAT_TTL_S = env_float("FLEETDECK_MISSION_HEARTBEAT_TTL_S", 6.0, minimum=2.0)
FLEETDECK_MISSION_REAP_PERIOD_S = env_float("FLEETDECK_MISSION_REAP_PERIOD_S", 2.0, minimum=0.2)
FLEETDECK_MISSION_DISPATCH_PERIOD_S = env_float("FLEETDECK_MISSION_DISPATCH_PERIOD_S", 1.0, minimum=0.2)
FLEETDECK_MISSION_REQUEUE_S = env_float("FLEETDECK_MISSION_REQUEUE_S", 60.0, minimum=5.0)
#: Largest mission source accepted at upload (bytes of UTF-8).
FLEETDECK_MISSION_MAX_SOURCE_BYTES = env_int("FLEETDECK_MISSION_MAX_SOURCE_BYTES", 262_144, minimum=1024)
#: How long ``DELETE /api/missions/{id}`` waits for a running mission to end before answering 202.
FLEETDECK_MISSION_CANCEL_WAIT_S = env_float("FLEETDECK_MISSION_CANCEL_WAIT_S", 3.0, minimum=0.0)


def _throttle_rate(name: str, default: str) -> str:
    """A DRF throttle rate ("30/second", "100/minute"): refused by name when DRF would misread it."""
    value = env_str(name, default)
    if not re.fullmatch(r"[1-9][0-9]*/(s|sec|second|m|min|minute|h|hour|d|day)", value):
        raise ImproperlyConfigured(
            f"environment variable {name}={value!r} is not a rate such as 30/second or 100/minute"
        )
    return value


# The REST API (fleet/api): token auth first, so that an anonymous API client gets 401 with a
# WWW-Authenticate header; sessions for the pages. Roles (accounts.roles) are checked per view.
REST_FRAMEWORK: dict[str, Any] = {
    "DEFAULT_SCHEMA_CLASS": "drf_spectacular.openapi.AutoSchema",
    "DEFAULT_AUTHENTICATION_CLASSES": [
        "accounts.tokens.TokenRoleAuthentication",
        "rest_framework.authentication.SessionAuthentication",
    ],
    "DEFAULT_PERMISSION_CLASSES": ["fleet.api.permissions.IsViewer"],
    "EXCEPTION_HANDLER": "fleet.api.exceptions.handle_exception",
    # JSON from outside by the protocol's rules: a key given twice, a lone surrogate ... is a 400.
    "DEFAULT_PARSER_CLASSES": [
        "fleet.api.parsers.StrictJSONParser",
        "rest_framework.parsers.FormParser",
        "rest_framework.parsers.MultiPartParser",
    ],
    "DEFAULT_THROTTLE_RATES": {
        # Per user (per address when anonymous) on POST /api/drones/{id}/cmd.
        "drone-commands": _throttle_rate("FLEETDECK_CMD_THROTTLE", "30/second"),
    },
}
#: Longest ``?timeout=`` of ``POST /api/drones/{id}/cmd?wait=...`` (seconds): a waiting request
#: holds a worker thread, so it is bounded.
FLEETDECK_CMD_WAIT_MAX_S = env_float("FLEETDECK_CMD_WAIT_MAX_S", 60.0, minimum=0.1)

SPECTACULAR_SETTINGS = {
    "TITLE": "Fleetdeck API",
    "DESCRIPTION": "Ground station and mission platform for fleets of aerial drones.",
    "VERSION": "0.1.0",
    # 3.1 schemas are JSON Schema 2020-12, the dialect of agent/protocol/schemas.py: the command
    # and telemetry shapes are published as the protocol defines them, not retyped.
    "OAS_VERSION": "3.1.0",
    "SERVE_PERMISSIONS": ["rest_framework.permissions.AllowAny"],
    "ENUM_NAME_OVERRIDES": {
        "DroneState": "fleet.api.serializers.DRONE_STATES",
        "DroneError": "fleet.api.serializers.DRONE_ERRORS",
        "DroneWarning": "fleet.api.serializers.DRONE_WARNINGS",
        "ConflictCode": "fleet.api.serializers.CONFLICT_CODES",
    },
    "POSTPROCESSING_HOOKS": [
        "drf_spectacular.hooks.postprocess_schema_enums",
        "fleet.api.openapi.add_protocol_components",
    ],
}

# --- Security: login lockout, client addresses behind proxies ----------------------------------
# Failed logins on every page built on Django's login form (/api-auth/login/, /admin/login/) are
# counted per user name and per client address in the database (django-axes): after
# FLEETDECK_LOGIN_FAILURE_LIMIT failures within FLEETDECK_LOGIN_LOCKOUT_S seconds, that name and
# that address are locked for FLEETDECK_LOGIN_LOCKOUT_S after the last failure (429 and a page
# saying until when, accounts/lockout.py). Attempts while locked are refused and not counted, so
# the lock ends when the page says. API tokens are not affected.
AUTHENTICATION_BACKENDS = [
    "axes.backends.AxesStandaloneBackend",  # first: refuses a locked-out login before any check
    "django.contrib.auth.backends.ModelBackend",
]
FLEETDECK_LOGIN_FAILURE_LIMIT = env_int("FLEETDECK_LOGIN_FAILURE_LIMIT", 10, minimum=1, maximum=1000)
FLEETDECK_LOGIN_LOCKOUT_S = env_int("FLEETDECK_LOGIN_LOCKOUT_S", 900, minimum=1, maximum=7 * 24 * 3600)
AXES_FAILURE_LIMIT = FLEETDECK_LOGIN_FAILURE_LIMIT
AXES_COOLOFF_TIME = timedelta(seconds=FLEETDECK_LOGIN_LOCKOUT_S)
AXES_LOCKOUT_PARAMETERS = ["username", "ip_address"]  # each on its own
AXES_RESET_COOL_OFF_ON_FAILURE_DURING_LOCKOUT = False
AXES_LOCKOUT_CALLABLE = "accounts.lockout.lockout_response"
AXES_CLIENT_IP_CALLABLE = "accounts.lockout.client_address"
AXES_SENSITIVE_PARAMETERS: list[str] = []  # the log names who failed and from where (never a password)
# Reverse proxies in front of the web processes (docs/deployment.md): the client address, for the
# lockout and the command throttle, is then taken from X-Forwarded-For as the outermost proxy saw it.
FLEETDECK_TRUSTED_PROXIES = env_int("FLEETDECK_TRUSTED_PROXIES", 0, minimum=0, maximum=10)
REST_FRAMEWORK["NUM_PROXIES"] = FLEETDECK_TRUSTED_PROXIES

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "formatters": {"plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}},
    "handlers": {"console": {"class": "logging.StreamHandler", "formatter": "plain"}},
    "root": {"handlers": ["console"], "level": env_str("LOG_LEVEL", "INFO").upper()},
}

# Browser pages, continued: Swagger UI's files from drf_spectacular_sidecar (see above).
SPECTACULAR_SETTINGS.update(
    {"SWAGGER_UI_DIST": "SIDECAR", "SWAGGER_UI_FAVICON_HREF": "SIDECAR", "REDOC_DIST": "SIDECAR"}
)
