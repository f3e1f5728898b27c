"""Front-end benchmark (not a test): the fleet page in headless Chromium with N synthetic drones at
5 Hz, through the real path (ROS 2 → bridge → Redis → daphne → /ws/fleet → the page).

    .venv/bin/python bench/bench_frontend.py --drones 200,1000 [--seconds 15] [--loads 3] [--profile DIR]
        [--source bridge|redis]

Per N: ``bench/load_telemetry.py`` publishes N drones' telemetry on the bridge's topic; once the
ground knows all N, a viewer logged in through the login page opens the fleet page (built front-end,
served by daphne as ``./fleetdeck run`` serves it) with one drone selected, and the page reports

- *first drone drawn*: from the navigation's start (``performance.timeOrigin``) to the first canvas
  frame that showed a drone, over ``--loads`` page loads (median and worst);
- *fps*: animation frames the page delivered per second over ``--seconds`` while telemetry streams
  (requestAnimationFrame callbacks: a main thread busy with frames, list or panel updates delivers
  fewer), with the 95th-percentile and worst frame interval;
- *map redraws* per second and the draw's duration (p50, p95), telemetry samples received per
  second, and samples the server dropped because the page read too slowly;
- *CPU* over the fps measurement, in % of one core: of the load generator, the bridge, daphne, Redis
  (when it is local), Chromium with its renderer and GPU processes, and the whole host (200 is both
  cores of a 2-core machine busy throughout), to tell which part a starved row was short of.

With ``--source redis`` the page loads go through the real path as always; then the ROS 2 load and
the bridge are stopped and ``bench/redis_telemetry.py`` writes the same telemetry to Redis as the
bridge would, so that the fps is measured under the full load even where the bridge, on the same
cores as the browser, cannot deliver it.

With ``--profile DIR`` the fps measurement runs under Chromium's JavaScript sampling profiler (CDP
``Profiler``, which costs the page some speed: the figures of such a run are not the benchmark's):
the profile is written to ``DIR/fleet-<N>.cpuprofile`` (DevTools, Performance panel, opens it) and
the functions with the most self time are printed.

Targets: ≥ 50 fps with 200 drones, ≥ 30 fps with 1,000, first drone drawn ≤ 1 s. The browser,
daphne, the bridge and the load generator share this machine's two cores; each row starts by
measuring how late a 1 ms sleep wakes up, so a busy host shows as such.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil
import redis

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common import (
    Child,
    CpuMeter,
    bridge_env,
    create_user,
    free_port,
    migrate,
    percentile,
    print_results,
    redis_server_pid,
    ros_bench_session,
    start_bridge,
    start_daphne,
    wake_up_lateness,
)

from fleet.bridge import keys
from tests.support.browser import chromium, log_in

ROOT = Path(__file__).resolve().parents[1]
PREFIX = "load"
USER, PASSWORD = "bench-viewer", "bench-pw-1"  # common.create_user's password
#: The web server as deployed (docs/deployment.md), and the map without tiles (no internet here).
PAGE_ENV = {
    "DEBUG": "0",
    "SECRET_KEY": "bench-only-" + os.urandom(16).hex(),
    "ALLOWED_HOSTS": "127.0.0.1",
    "LOG_LEVEL": "WARNING",
    "FLEETDECK_TILE_URL": "none",
}

#: Runs in the page: animation frames for `seconds`, and what the page drew and received meanwhile.
MEASURE_JS = """
async (seconds) => {
  const fd = window.fleetdeck;
  const drawsBefore = fd.layer.stats.frames;
  const versionBefore = fd.store.version;
  const droppedBefore = fd.dropped.samples;
  const drawTimes = [];
  let lastDraws = drawsBefore;
  const intervals = [];
  const started = performance.now();
  let last = started;
  await new Promise((resolve) => {
    const tick = (now) => {
      intervals.push(now - last);
      last = now;
      if (fd.layer.stats.frames !== lastDraws) {
        lastDraws = fd.layer.stats.frames;
        drawTimes.push(fd.layer.stats.lastDrawMs);
      }
      if (now - started < seconds * 1000) requestAnimationFrame(tick);
      else resolve();
    };
    requestAnimationFrame(tick);
  });
  const elapsed = (performance.now() - started) / 1000;
  let received = 0;
  for (const view of fd.store.drones.values()) received += view.telemetry ? 1 : 0;
  return {
    elapsed,
    frames: intervals.length,
    intervals,
    draws: fd.layer.stats.frames - drawsBefore,
    drawTimes,
    storeUpdates: fd.store.version - versionBefore,
    dropped: fd.dropped.samples - droppedBefore,
    drawnDrones: fd.layer.stats.drawnDrones,
    withTelemetry: received,
    link: fd.linkStatus().state,
  };
}
"""

#: Counts telemetry samples as they arrive (installed before the measurement).
COUNT_SAMPLES_JS = """
() => {
  const fd = window.fleetdeck;
  const original = fd.store.applyTelemetry.bind(fd.store);
  window.__samples = 0;
  fd.store.applyTelemetry = (frame) => {
    window.__samples += Object.keys(frame.drones).length;
    original(frame);
  };
}
"""


def profile_top(profile: dict[str, Any], count: int = 15) -> list[tuple[float, str]]:
    """The ``count`` functions with the most self time in a CDP CPU profile: (ms, "name url:line")."""
    nodes = {node["id"]: node for node in profile["nodes"]}
    self_us: dict[int, float] = {}
    for node_id, delta in zip(profile["samples"], profile["timeDeltas"], strict=True):
        self_us[node_id] = self_us.get(node_id, 0.0) + delta
    by_function: dict[str, float] = {}
    for node_id, micros in self_us.items():
        frame = nodes[node_id]["callFrame"]
        where = frame["url"].rsplit("/", 1)[-1]
        name = (
            f"{frame['functionName'] or '(anonymous)'} {where}:{frame['lineNumber'] + 1}"
            if where
            else frame["functionName"]
        )
        by_function[name] = by_function.get(name, 0.0) + micros
    ranked = sorted(by_function.items(), key=lambda item: -item[1])[:count]
    return [(round(micros / 1000, 1), name) for name, micros in ranked]


def wait_drones(client: redis.Redis, n: int, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while client.scard("fd:drones") < n:
        if time.monotonic() > deadline:
            raise RuntimeError(
                f"the ground knows {client.scard('fd:drones')} drones of {n} after {timeout_s} s"
            )
        time.sleep(0.2)


FIRST_DRAWN = "window.fleetdeck.layer.stats.firstDroneDrawnAt"

#: Installed before every page load: when the websocket opened and when its first frames arrived
#: (ms since the navigation's start), to break the time to the first drone down.
SOCKET_TIMES_JS = """
(() => {
  const Native = window.WebSocket;
  const times = (window.__socketTimes = { created: null, open: null, frames: [] });
  window.WebSocket = class extends Native {
    constructor(...args) {
      super(...args);
      times.created = performance.now();
      this.addEventListener("open", () => (times.open = performance.now()));
      this.addEventListener("message", (event) => {
        if (times.frames.length < 40) times.frames.push([performance.now(), String(event.data).slice(0, 60)]);
      });
    }
  };
})();
"""

#: The breakdown of one load, read once the first drone is drawn.
LOAD_BREAKDOWN_JS = """
() => {
  const nav = performance.getEntriesByType("navigation")[0];
  const t = window.__socketTimes;
  const parts = t.frames.filter(([, head]) => head.startsWith('{"type":"snapshot"'));
  const last = parts.find(([, head]) => /"part":(\\d+),"parts":\\1,/.test(head));
  return {
    html: nav.responseEnd,
    dom_ready: nav.domContentLoadedEventEnd,
    socket_created: t.created,
    socket_open: t.open,
    snapshot_first_part: parts.length ? parts[0][0] : null,
    snapshot_last_part: last ? last[0] : null,
    snapshot_parts: parts.length,
    drawn: window.fleetdeck.layer.stats.firstDroneDrawnAt,
  };
}
"""
#: What the page knows, for the message of a wait that timed out.
STATE_JS = """() => { const fd = window.fleetdeck; if (!fd) return "no page handle";
  return {drones: fd.store.drones.size, link: fd.linkStatus(), stats: fd.layer.stats}; }"""


def wait_page(page: Any, condition: str, timeout_s: float = 120) -> None:
    """Until ``condition`` holds in the page (polled every 100 ms, not per animation frame: a busy
    page delivers few frames), or a RuntimeError with what the page knows."""
    try:
        page.wait_for_function(condition, polling=100, timeout=timeout_s * 1000)
    except Exception as exc:
        raise RuntimeError(f"the page never met {condition}: {page.evaluate(STATE_JS)}") from exc


def trace_top(trace: dict[str, Any], count: int = 15) -> list[tuple[float, str]]:
    """The ``count`` kinds of task with the most time on the page's main thread in a Chromium
    trace: (ms, name). Tasks nest (a ``RunTask`` holds a ``FunctionCall``), so the rows overlap."""
    events = trace["traceEvents"]
    main = {
        (e["pid"], e["tid"])
        for e in events
        if e.get("ph") == "M" and e.get("name") == "thread_name" and e["args"].get("name") == "CrRendererMain"
    }
    by_name: dict[str, float] = {}
    for e in events:
        if e.get("ph") == "X" and (e.get("pid"), e.get("tid")) in main:
            by_name[e["name"]] = by_name.get(e["name"], 0.0) + e.get("dur", 0)
    ranked = sorted(by_name.items(), key=lambda item: -item[1])[:count]
    return [(round(micros / 1000, 1), name) for name, micros in ranked]


TRACE_CATEGORIES = ["devtools.timeline", "disabled-by-default-devtools.timeline", "v8", "blink"]


def measure(
    browser: Any, context: Any, page: Any, n: int, args: argparse.Namespace
) -> tuple[dict, int, dict | None]:
    """The page's figures over ``args.seconds``, the telemetry samples it received meanwhile, and
    when ``args.profile`` asks for it, the top functions of its CPU profile and the top tasks of
    its main thread."""
    samples_before = page.evaluate("() => window.__samples")
    cdp = None
    if args.profile is not None:
        args.profile.mkdir(parents=True, exist_ok=True)
        cdp = context.new_cdp_session(page)
        cdp.send("Profiler.enable")
        cdp.send("Profiler.setSamplingInterval", {"interval": 500})
        cdp.send("Profiler.start")
        browser.start_tracing(page=page, categories=TRACE_CATEGORIES)
    got = page.evaluate(MEASURE_JS, args.seconds)
    samples = page.evaluate("() => window.__samples") - samples_before
    if cdp is None:
        return got, samples, None
    trace = json.loads(browser.stop_tracing())
    (args.profile / f"fleet-{n}.trace.json").write_text(json.dumps(trace))
    profile = cdp.send("Profiler.stop")["profile"]
    (args.profile / f"fleet-{n}.cpuprofile").write_text(json.dumps(profile))
    return got, samples, {"functions_self_ms": profile_top(profile), "main_thread_ms": trace_top(trace)}


#: ``--seconds`` of a load that runs until the benchmark stops it, once the page is measured.
UNTIL_STOPPED_S = "3600"


def bypass_bridge(
    gen: subprocess.Popen[bytes],
    bridge: Child,
    n: int,
    *,
    args: argparse.Namespace,
    env: dict[str, str],
    work: Path,
) -> Child:
    """Stop the ROS 2 load and the bridge, and write the same telemetry to Redis as the bridge
    would (bench/redis_telemetry.py, until stopped); returns that writer once it is warm."""
    gen.terminate()
    gen.wait(30)
    bridge.stop()
    source = Child(
        [sys.executable, "bench/redis_telemetry.py", env["REDIS_URL"], "-n", str(n),
         "--seconds", UNTIL_STOPPED_S, "--prefix", PREFIX, "--rate-hz", str(args.rate_hz)],
        env, work / f"redis-source-{n}.log",
    )  # fmt: skip
    time.sleep(args.warm_up)
    return source


def metered(
    browser: Any,
    context: Any,
    page: Any,
    n: int,
    *,
    args: argparse.Namespace,
    pids: dict[str, int | None],
    client: redis.Redis,
) -> tuple[dict, int, dict | None, dict[str, int], dict[str, int]]:
    """:func:`measure`, with the CPU of each process of ``pids`` and of the host, and the bridge's
    telemetry counters a second, over the same window."""
    counted_before = bridge_telemetry_counts(client)
    meters = process_meters(pids)
    host = HostMeter()
    got, samples, top = measure(browser, context, page, n, args)
    cpu = {name: round(meter.stop()) for name, meter in meters.items()}
    cpu["host"] = round(host.stop())
    bridge_counts = {
        name: round((count - counted_before.get(name, 0)) / got["elapsed"])
        for name, count in bridge_telemetry_counts(client).items()
    }
    return got, samples, top, cpu, bridge_counts


def start_load(n: int, args: argparse.Namespace, env: dict[str, str], work: Path) -> subprocess.Popen[bytes]:
    """``bench/load_telemetry.py`` for N drones, until stopped once the page is measured: a fixed
    time ran out on a slow host (1,000 drones registering, page loads of seconds) before the
    measurement ended, and the page received nothing."""
    return subprocess.Popen(
        [
            sys.executable,
            "bench/load_telemetry.py",
            "-n",
            str(n),
            "--seconds",
            UNTIL_STOPPED_S,
            "--prefix",
            PREFIX,
            "--topic",
            env["FLEETDECK_TOPIC_TELEM"],
            "--rate-hz",
            str(args.rate_hz),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=(work / f"load-{n}.log").open("w"),
    )  # fmt: skip  (its end is in the log, not on the terminal)


def run_one(n: int, args: argparse.Namespace, redis_url: str, work: Path) -> dict[str, Any]:
    database_url = f"sqlite:///{work / f'db-{n}.sqlite3'}"
    env = bridge_env({**os.environ, **PAGE_ENV, "FLEETDECK_MAX_DRONES": str(n + 10)}, redis_url, database_url)
    migrate(env)
    create_user(env, USER, "viewer")
    client = redis.Redis.from_url(redis_url, decode_responses=True)
    client.flushdb()
    lateness = wake_up_lateness()
    bridge = start_bridge(env, work / f"bridge-{n}.log", client)
    port = free_port()
    web = start_daphne(env, port, work / f"daphne-{n}.log")
    gen = start_load(n, args, env, work)
    base = f"http://127.0.0.1:{port}"
    source: Child | None = None
    try:
        wait_drones(client, n)
        time.sleep(args.warm_up)
        with chromium() as browser:
            context = browser.new_context(viewport={"width": 1366, "height": 768})
            page = context.new_page()
            errors: list[str] = []
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            log_in(page, base, USER, PASSWORD)
            page.add_init_script(SOCKET_TIMES_JS)
            loads = []
            for _ in range(args.loads):
                page.goto(f"{base}/")
                wait_page(page, f"() => window.fleetdeck && {FIRST_DRAWN} !== null")
                loads.append(page.evaluate(LOAD_BREAKDOWN_JS))
            first_drawn = [load["drawn"] for load in loads]
            wait_page(page, f"() => window.fleetdeck.store.drones.size >= {n}")
            page.evaluate(f"() => window.fleetdeck.select('{PREFIX}0000')")
            page.evaluate(COUNT_SAMPLES_JS)
            page.wait_for_timeout(2000)  # the panel's first sensor poll and chart
            pids = {"daphne": web.pid, "redis": redis_server_pid(redis_url), "chromium": chromium_pid()}
            if args.source == "redis":
                source = bypass_bridge(gen, bridge, n, args=args, env=env, work=work)
                pids["redis_source"] = source.pid
            else:
                pids |= {"load_generator": gen.pid, "bridge": bridge.pid}
            got, samples, top, cpu, bridge_counts = metered(
                browser, context, page, n, args=args, pids=pids, client=client
            )
            context.close()
    finally:
        gen.terminate()
        gen.wait(30)
        if source is not None:
            source.stop()
        web.stop()
        bridge.stop()
    intervals = got["intervals"][1:]  # the first interval is from the start, not between frames
    return {
        "drones": n,
        "source": args.source,
        "rate_hz": args.rate_hz,
        "fps": round(got["frames"] / got["elapsed"], 1),
        "frame_ms_p95": round(percentile(intervals, 0.95), 1),
        "frame_ms_max": round(max(intervals), 1),
        "redraws_per_s": round(got["draws"] / got["elapsed"], 1),
        "draw_ms_p50": round(percentile(got["drawTimes"], 0.5), 2),
        "draw_ms_p95": round(percentile(got["drawTimes"], 0.95), 2),
        "samples_per_s": round(samples / got["elapsed"], 0),
        "bridge_telemetry_per_s": bridge_counts,
        "expected_samples_per_s": n * args.rate_hz,
        "dropped_samples": got["dropped"],
        "drones_drawn": got["drawnDrones"],
        "first_drone_drawn_ms_median": round(statistics.median(first_drawn), 0),
        "first_drone_drawn_ms_max": round(max(first_drawn), 0),
        "first_load_breakdown_ms": [{k: v if v is None else round(v) for k, v in x.items()} for x in loads],
        "loads": args.loads,
        "link": got["link"],
        "console_errors": errors,
        "cpu_percent": cpu,
        "sleep_1ms_late_p99_ms": round(lateness["p99"], 2),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        **({"profile": top} if top is not None else {}),
    }


def chromium_pid() -> int:
    """The browser's own process (Playwright's driver started it): its renderer and GPU processes
    are its children, which :class:`CpuMeter` counts with it."""
    ours = {proc.pid: proc for proc in psutil.Process().children(recursive=True)}
    binary = {pid for pid, proc in ours.items() if "chromium" in proc.exe()}
    roots = [pid for pid in binary if ours[pid].ppid() not in binary]
    if len(roots) != 1:
        raise RuntimeError(f"expected one Chromium among this benchmark's processes, found {roots}")
    return roots[0]


def process_meters(pids: dict[str, int | None]) -> dict[str, CpuMeter]:
    """A started CPU meter for each process found (Redis is not metered when it is not local)."""
    return {name: CpuMeter(pid).start() for name, pid in pids.items() if pid is not None}


class HostMeter:
    """The whole machine's busy CPU (every process, ours and others') between its creation and
    :meth:`stop`, as % of one core: 200 is both cores of this machine busy throughout."""

    def __init__(self) -> None:
        self._times0, self._wall0 = psutil.cpu_times(), time.monotonic()

    @staticmethod
    def _busy(times: Any) -> float:
        return sum(times) - times.idle - getattr(times, "iowait", 0.0)

    def stop(self) -> float:
        busy = self._busy(psutil.cpu_times()) - self._busy(self._times0)
        return 100.0 * busy / max(1e-9, time.monotonic() - self._wall0)


def bridge_telemetry_counts(client: redis.Redis) -> dict[str, int]:
    """The bridge's telemetry counters (``fd:bridge:counters``: received, written, dropped by
    reason), to tell where samples the page did not get were lost."""
    counters = client.hgetall(keys.COUNTERS)
    return {name: int(value) for name, value in counters.items() if "telemetry" in name}


def summary(row: dict[str, Any]) -> str:
    return (
        f"{row['drones']} drones at {row['rate_hz']:g} Hz from {row['source']}: {row['fps']} fps (frame p95 "
        f"{row['frame_ms_p95']} ms, max {row['frame_ms_max']} ms), {row['redraws_per_s']} redraws/s "
        f"(draw p50 {row['draw_ms_p50']} ms, p95 {row['draw_ms_p95']} ms), {row['samples_per_s']:.0f} of "
        f"{row['expected_samples_per_s']:.0f} samples/s received, {row['dropped_samples']} dropped; "
        f"first drone drawn {row['first_drone_drawn_ms_median']:.0f} ms (max "
        f"{row['first_drone_drawn_ms_max']:.0f} ms over {row['loads']} loads); "
        f"1 ms sleep late p99 {row['sleep_1ms_late_p99_ms']} ms; bridge, telemetry a second: "
        f"{row['bridge_telemetry_per_s']}; CPU % of a core: {row['cpu_percent']}{short_of_telemetry(row)}"
    )


#: Below this share of the published samples, a row's fps is not that of a page under full load.
FULL_LOAD_SHARE = 0.9


def short_of_telemetry(row: dict[str, Any]) -> str:
    """A warning when the ground delivered the page too little of the load (docs/performance.md:
    on a starved host the load generator's DDS writer stalls behind the bridge)."""
    share = row["samples_per_s"] / row["expected_samples_per_s"]
    if share >= FULL_LOAD_SHARE:
        return ""
    return f"; NOT UNDER FULL LOAD: the page received {share:.0%} of the telemetry, its fps says little"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", default="200,1000")
    parser.add_argument("--seconds", type=float, default=15.0, help="fps measurement per row")
    parser.add_argument("--rate-hz", type=float, default=5.0)
    parser.add_argument(
        "--source",
        choices=("bridge", "redis"),
        default="bridge",
        help="the fps measurement's telemetry: through ROS 2 and the bridge, or written to Redis as the "
        "bridge writes it (bench/redis_telemetry.py; the bridge stopped): what the page does under the full "
        "load when the bridge cannot deliver it",
    )
    parser.add_argument("--loads", type=int, default=3, help="page loads timed per row")
    parser.add_argument("--warm-up", type=float, default=3.0)
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--profile", type=Path, help="profile the page's JavaScript; write the profiles here")
    args = parser.parse_args()

    with ros_bench_session() as redis_url, tempfile.TemporaryDirectory(prefix="bench-frontend-") as tmp:
        results = []
        for n in (int(x) for x in args.drones.split(",")):
            row = run_one(n, args, redis_url, Path(tmp))
            results.append(row)
            print(summary(row), flush=True)
        print_results(results, args.json)


if __name__ == "__main__":
    main()
