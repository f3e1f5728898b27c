"""Settings of the bridge process beyond the domain's :class:`FleetSettings`, from the environment.

Each value may also be given as a Django setting of the same name (tests and deployments that
prefer settings files). The strict parsers of :mod:`fleet.domain.env` refuse bad values, and
:meth:`BridgeConfig.load` raises the first as Django's ``ImproperlyConfigured``, naming the variable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from django.conf import settings as django_settings
from django.core.exceptions import ImproperlyConfigured

from fleet import retention
from fleet.domain.env import SettingsError, env_int, env_str
from fleet.domain.settings import FleetSettings

#: No hook: every request to end a mission goes to the mission's end stream in any case.
DEFAULT_MISSION_END_HOOK = ""

#: DDS keep-last depth of the telemetry subscription: 0.2 s of 1,000 drones at 5 Hz. The bridge's
#: callback only queues (fleet/bridge/node.py), so samples wait in this history only while the
#: executor thread waits for the GIL or a CPU; the ingest queue behind it absorbs the longer
#: backlogs. A deeper history costs more than it holds: Fast DDS searches it linearly for every
#: missing sample of each writer's heartbeat, and with 5,000 samples, once the bridge fell behind,
#: its DDS threads spent up to 70 % of a core in that search and the bridge received a quarter to
#: half of what it did with 1,000 (docs/performance.md, "The telemetry subscription's depth").
TELEMETRY_DEPTH = 1000


@dataclass(frozen=True)
class BridgeConfig:
    fleet: FleetSettings
    redis_url: str
    #: The keystore directory (agent/protocol/keystore.py): the ground's signing key, created at
    #: the first start, and one key file per known drone.
    keystore: Path
    #: Dotted path of ``hook(event: MissionEndRequested) -> None``, called for every request to end
    #: a mission besides writing it to the mission's end stream (``keys.mission_end``), on a
    #: thread of its own; empty for none.
    mission_end_hook: str = DEFAULT_MISSION_END_HOOK
    #: Minimum ms between two history rows of one drone (0 keeps every message). At 1,000 drones
    #: at 5 Hz every message would be 430 million rows a day; one a second is enough to replay.
    history_interval_ms: int = 1000
    #: How often history and log rows are bulk-inserted.
    db_flush_ms: int = 1000
    #: Telemetry history older than this is deleted by the bridge (fleet/retention.py) ...
    retention_days: int = retention.DEFAULT_RETENTION_DAYS
    #: ... checked this often (and once at start).
    purge_period_s: int = retention.DEFAULT_PURGE_PERIOD_S
    #: DDS history depth of the telemetry subscription (:data:`TELEMETRY_DEPTH`).
    telemetry_depth: int = TELEMETRY_DEPTH
    #: Depth of the status and sensor subscriptions.
    status_depth: int = 1000
    #: TTL of ``fd:bridge:alive`` (refreshed every second).
    alive_ttl_s: int = 3
    #: Messages waiting for the ingest thread beyond which new ones are dropped (and counted)
    #: instead of growing memory without bound.
    max_backlog: int = 200_000

    @classmethod
    def load(cls, environ: Mapping[str, str] | None = None) -> BridgeConfig:
        env = dict(os.environ if environ is None else environ)
        for name in (
            "FLEETDECK_MISSION_END_HOOK",
            "FLEETDECK_KEYSTORE",
            "FLEETDECK_TELEMETRY_HISTORY_INTERVAL_MS",
            "FLEETDECK_BRIDGE_DB_FLUSH_MS",
            "FLEETDECK_BRIDGE_TELEMETRY_DEPTH",
            "FLEETDECK_BRIDGE_STATUS_DEPTH",
            "FLEETDECK_BRIDGE_MAX_BACKLOG",
            "FLEETDECK_TELEMETRY_RETENTION_DAYS",
            "FLEETDECK_TELEMETRY_PURGE_PERIOD_S",
        ):
            if name not in env and hasattr(django_settings, name):
                env[name] = str(getattr(django_settings, name))
        try:
            return cls._from(env)
        except (SettingsError, ValueError) as exc:
            raise ImproperlyConfigured(str(exc)) from None

    @classmethod
    def _from(cls, env: Mapping[str, str]) -> BridgeConfig:
        return cls(
            fleet=FleetSettings.from_environ(env),
            redis_url=django_settings.REDIS_URL,
            keystore=Path(env_str("FLEETDECK_KEYSTORE", str(Path(django_settings.VAR_DIR) / "keys"), env)),
            mission_end_hook=env_str("FLEETDECK_MISSION_END_HOOK", DEFAULT_MISSION_END_HOOK, env),
            history_interval_ms=env_int("FLEETDECK_TELEMETRY_HISTORY_INTERVAL_MS", 1000, env, minimum=0),
            db_flush_ms=env_int("FLEETDECK_BRIDGE_DB_FLUSH_MS", 1000, env, minimum=10),
            telemetry_depth=env_int("FLEETDECK_BRIDGE_TELEMETRY_DEPTH", TELEMETRY_DEPTH, env, minimum=1),
            status_depth=env_int("FLEETDECK_BRIDGE_STATUS_DEPTH", 1000, env, minimum=1),
            max_backlog=env_int("FLEETDECK_BRIDGE_MAX_BACKLOG", 200_000, env, minimum=100),
            retention_days=retention.retention_days(env),
            purge_period_s=env_int(
                "FLEETDECK_TELEMETRY_PURGE_PERIOD_S", retention.DEFAULT_PURGE_PERIOD_S, env, minimum=1
            ),
        )
