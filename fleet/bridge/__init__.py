"""The fleet bridge (``manage.py fleet_bridge``): the ground's only ROS 2 participant.

Threads, each with one job, so the ROS 2 callbacks never wait for Redis or the database:

- ``ros``: the EventsExecutor; callbacks only stamp the message and queue it (:mod:`.node`);
- ``ingest``: owns the :class:`~fleet.domain.updater.StatusUpdater`, decodes and applies every
  message, tick and command, and turns the events into writes (:mod:`.ingest`);
- ``redis-writer``: pipelines those writes in batches (:mod:`.redis_writer`);
- ``db-writer``: bulk-inserts telemetry history and event log rows about once a second (:mod:`.db_writer`);
- ``command-pump``: BRPOPs commands and mission requests from Redis (:mod:`.pump`);
- ``monitor``: monitor ticks, the ground heartbeat, the alive key and counter flushes (:mod:`.monitor`).

None of them may die alone: one that does ends the process, heartbeat first (:mod:`.watch`).

This package must stay importable without rclpy for the client: only :mod:`.node` and
:mod:`.service` import it.
"""
