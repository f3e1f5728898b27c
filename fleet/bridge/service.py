"""Wires the bridge's threads together, starts them in order and stops them flushing everything."""

from __future__ import annotations

import json
import logging
import signal
import threading
from typing import Any

import redis

from agent.protocol.keystore import KeyFileError, Keystore
from agent.ros_spin import STOP_SIGNALS, init_ros, shut_down, spin_until_stopped
from fleet.bridge import keys
from fleet.bridge.auth import BridgeAuth
from fleet.bridge.config import BridgeConfig
from fleet.bridge.counters import Counters
from fleet.bridge.db_writer import DbWriter
from fleet.bridge.hooks import HookRunner, load_hook
from fleet.bridge.ingest import Ingest
from fleet.bridge.monitor import Monitor
from fleet.bridge.pump import CommandPump
from fleet.bridge.redis_writer import RedisWriter
from fleet.bridge.watch import ThreadWatch
from fleet.domain.env import redacted
from fleet.domain.updater import StatusUpdater
from fleet.redis_values import text, texts
from fleet.runtime import calm_gc

log = logging.getLogger("fleet.bridge")


class BridgeStartError(RuntimeError):
    """The bridge cannot start (Redis unreachable, bad configuration)."""


class BridgeFailed(RuntimeError):
    """One of the bridge's threads died: the bridge stopped rather than run half alive."""


def load_records(client: redis.Redis) -> list[dict[str, Any]]:
    """The drones a previous bridge wrote, each record given its latest telemetry (which the
    record does not hold: it is rewritten only when the drone's info changes)."""
    drone_ids = sorted(text(member) for member in client.smembers(keys.DRONES))
    if not drone_ids:
        return []
    raw_records = texts(client.mget([keys.record(d) for d in drone_ids]))
    raw_telem = texts(client.mget([keys.telem(d) for d in drone_ids]))
    records = []
    for drone_id, raw, telem_raw in zip(drone_ids, raw_records, raw_telem, strict=True):
        if raw is None:
            continue
        try:
            record = json.loads(raw)
            if telem_raw is not None:
                telem = json.loads(telem_raw)
                received = telem.pop("receivedMs", None)
                record["telem"] = telem
                if isinstance(received, int) and received > (record.get("lastMessage") or 0):
                    record["lastMessage"] = received
        except (ValueError, AttributeError) as exc:
            log.warning("%s - ignoring the unreadable saved record: %s", drone_id, exc)
            continue
        records.append(record)
    return records


class Bridge:
    """The whole bridge; :meth:`run` for the command, :meth:`start`/:meth:`stop` for tests."""

    def __init__(self, config: BridgeConfig):
        self.config = config
        self.counters = Counters()
        self._stopped = threading.Event()
        self._ros_stop = threading.Event()
        self._started = False
        self._watch = ThreadWatch(self._thread_died)

    def start(self) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor

        from fleet.bridge.node import BridgeNode

        cfg, fleet = self.config, self.config.fleet
        writer_conn = redis.Redis.from_url(cfg.redis_url, decode_responses=True)
        try:
            writer_conn.ping()
            writer_conn.set(keys.EPOCH, "1", nx=True)  # what writes to it from now on relies on
            records = load_records(writer_conn)
        except redis.RedisError as exc:
            raise BridgeStartError(f"cannot reach Redis at {redacted(cfg.redis_url)}: {exc}") from None
        hook = load_hook(cfg.mission_end_hook) if cfg.mission_end_hook else None
        try:
            auth = BridgeAuth(Keystore(cfg.keystore), fleet.max_clock_skew_ms)
        except KeyFileError as exc:
            raise BridgeStartError(f"cannot use the keystore {cfg.keystore}: {exc}") from None
        before = set(threading.enumerate())
        self._watch.install()

        self.redis_writer = RedisWriter(writer_conn, self.counters, on_state_lost=self._redis_lost_state)
        self.db_writer = DbWriter(self.counters, cfg.db_flush_ms, cfg.retention_days, cfg.purge_period_s)
        self.hooks = HookRunner(hook) if hook is not None else None
        self.updater = StatusUpdater(fleet)
        self.ingest = Ingest(
            self.updater,
            self.redis_writer,
            self.db_writer,
            self.hooks,
            self.counters,
            auth=auth,
            publish_command=self._publish_command,
            history_interval_ms=cfg.history_interval_ms,
            max_backlog=cfg.max_backlog,
        )
        self.ingest.restore(records)
        for part in (self.redis_writer, self.db_writer, self.hooks, self.ingest):
            if part is not None:
                part.start()

        self._context = rclpy.Context()
        init_ros(self._context)
        self.node = BridgeNode(
            fleet,
            self.ingest,
            auth.heartbeat_signers,
            telemetry_depth=cfg.telemetry_depth,
            status_depth=cfg.status_depth,
            context=self._context,
        )
        self._executor = EventsExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._spin_thread = threading.Thread(target=self._spin, name="ros", daemon=True)
        self._spin_thread.start()

        pump_conn = redis.Redis.from_url(cfg.redis_url, decode_responses=True)
        self.pump = CommandPump(pump_conn, self.ingest, self.counters)
        self.monitor = Monitor(
            self.ingest,
            self.redis_writer,
            self.counters,
            self.node.publish_heartbeat,
            monitor_period_ms=fleet.monitor_period_ms,
            heartbeat_period_ms=fleet.heartbeat_period_ms,
            alive_ttl_s=cfg.alive_ttl_s,
        )
        self.pump.start()
        self.monitor.start()
        # Every thread started above is one the bridge cannot run without.
        self._watch.watch(set(threading.enumerate()) - before)
        self._started = True
        log.info(
            "Bridge %r running: %d drone(s) restored, keys in %s; telemetry on %s, statuses on %s, "
            "sensors on %s, commands on %s, heartbeat on %s every %d ms",
            fleet.node_name,
            len(records),
            cfg.keystore,
            fleet.telem_topic,
            fleet.status_topic,
            fleet.sensors_topic,
            fleet.cmd_topic,
            fleet.heartbeat_topic,
            fleet.heartbeat_period_ms,
        )

    def _spin(self) -> None:
        # spin_until_stopped, never EventsExecutor.spin() (see its docstring); this loop ends on
        # a flag. An exception ends the thread, and the watch the bridge.
        spin_until_stopped(self._executor, self._ros_stop, poll_s=0.2)

    def _redis_lost_state(self) -> None:
        """Redis restarted empty: the ingest thread, which holds the fleet, writes it all again."""
        self.ingest.submit_rebuild()

    def _thread_died(self, name: str) -> None:
        """Called once, on the dying thread: silence the heartbeat at once (the drones must be
        able to tell the ground is gone), then let the main thread stop the rest."""
        monitor = getattr(self, "monitor", None)
        if monitor is not None:
            monitor.halt()
        self._stopped.set()

    def _publish_command(self, payload: str) -> None:
        self.node.publish_command(payload)

    def request_stop(self, *_: Any) -> None:
        self._stopped.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._stopped.wait(timeout_s)

    def stop(self) -> None:
        """No new input first (commands, ROS 2), then drain every queue in order."""
        if not self._started:
            return
        self._started = False
        self._watch.stopping()
        if self._watch.dead is not None:
            self._clear_alive()  # now, not after the flushes: commands must get 503 at once
        self.pump.stop()
        self.monitor.stop()
        # The spin loop ends first; shutting the context down while spinning deadlocks.
        self._ros_stop.set()
        self._spin_thread.join(5)
        shut_down(self._executor, self.node, self._context)
        self.ingest.stop()
        if self.hooks is not None:
            self.hooks.stop()
        self.monitor.flush_counters()
        self.redis_writer.stop()
        self.db_writer.stop()
        self._clear_alive()
        self._watch.uninstall()
        log.info("Bridge stopped: %s", json.dumps(self.counters.totals(), sort_keys=True))

    def _clear_alive(self) -> None:
        try:
            redis.Redis.from_url(self.config.redis_url).delete(keys.ALIVE)
        except redis.RedisError as exc:
            log.warning("could not clear %s: %s", keys.ALIVE, exc)

    def run(self) -> None:
        """Start, serve until SIGINT/SIGTERM, stop cleanly; :class:`BridgeFailed` after one of
        its threads died (the process must then exit non-zero, for its supervisor to restart it)."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, self.request_stop)
        # A supervisor may start the bridge with these signals held until it handles them
        # (agent.launch.supervisor): one that came during Django's start is handled from here.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        try:
            self.start()
            calm_gc()  # after start: Django, rclpy and the restored fleet are loaded by now
            while not self._stopped.wait(1.0):
                self._watch.check()
        finally:
            self.stop()
            self._watch.uninstall()
        if self._watch.dead is not None:
            raise BridgeFailed(f"the bridge's {self._watch.dead!r} thread died (logged above)")
