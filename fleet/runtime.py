"""Process-wide tuning shared by the long-running ground processes (the bridge, the web server)."""

from __future__ import annotations

import gc
import threading

_frozen = False
_lock = threading.Lock()


def calm_gc() -> None:
    """Keep the cyclic garbage collector from stalling a busy process; once per process.

    Measured at 1,000 drones at 5 Hz (bench/bench_ground.py): full (generation 2) collections
    walked every object Django, rclpy and the libraries had created at start-up and held the GIL
    for 50-125 ms, several times a minute -- most of the p99 latency of the bridge and of the
    websocket push. What is alive once a process is serving lives as long as the process, so it is
    moved out of the collector's sight (``gc.freeze``); the collector still runs, over what is
    created afterwards, so garbage cycles are still reclaimed."""
    global _frozen  # noqa: PLW0603 -- once per process, by design
    with _lock:
        if _frozen:
            return
        _frozen = True
        gc.collect()
        gc.freeze()
