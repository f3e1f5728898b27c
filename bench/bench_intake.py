"""Telemetry decoding cost: the bridge's fast path against full schema validation (prints figures).

`fleet/bridge/intake.py` checks telemetry by hand because jsonschema is too slow for 5,000 msg/s.
This prints what each costs per message on this machine, so the claim stays a measurement rather
than a timed test (which would fail whenever the machine is busy).

Run: .venv/bin/python bench/bench_intake.py [--messages 20000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.protocol import validate
from fleet.bridge import intake
from fleet.tests import messages


def per_call_us(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Best of ``repeats`` rounds, in microseconds per call (the least disturbed round)."""
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - started) / calls)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20000, help="calls per round of the fast path")
    parser.add_argument("--repeats", type=int, default=5, help="rounds; the best is reported")
    args = parser.parse_args()
    raw = json.dumps(messages.telemetry("drone01"))
    fast = per_call_us(lambda: intake.decode("telemetry", raw), args.messages, args.repeats)
    slow_calls = max(args.messages // 20, 1)
    full = per_call_us(lambda: validate("telemetry", json.loads(raw)), slow_calls, args.repeats)
    print(f"telemetry, {len(raw)} bytes")
    print(f"  fast path (intake.decode):        {fast:8.1f} us/message")
    print(f"  full schema (json.loads+validate): {full:8.1f} us/message")
    print(f"  ratio:                             {full / fast:8.1f}x")
    print(f"  CPU at 5,000 msg/s: fast {fast * 5000 / 1e4:.1f} % of a core, full {full * 5000 / 1e4:.1f} %")


if __name__ == "__main__":
    main()
