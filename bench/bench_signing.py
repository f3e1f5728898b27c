"""Cost of message authentication per message (prints figures): sealing and opening envelopes.

Telemetry is the hot path: the bridge opens (verifies) every drone's telemetry, thousands a
second, and each agent seals its own at ``telemetryRateMs``. The ground's heartbeat is Ed25519,
one a second; commands are HMAC like telemetry. Best of five rounds.

Run: .venv/bin/python bench/bench_signing.py [--messages 20000]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_intake import per_call_us

from agent.protocol.keystore import new_ed25519_key, new_hmac_key
from agent.protocol.signing import Signer, Verifier
from fleet.bridge import intake
from fleet.tests import messages

REPEATS = 5


def _seal_and_open_us(
    signer: Signer, verifier: Verifier, stream: str, body: str, calls: int
) -> tuple[float, float]:
    """(seal, open) in us per message, best of ``REPEATS`` rounds; opening takes fresh envelopes
    (an envelope opens once: a second time it is a replay)."""
    seal = per_call_us(lambda: signer.seal(stream, body), calls, REPEATS)
    sealed = iter([signer.seal(stream, body).encode() for _ in range(calls * REPEATS)])
    return seal, per_call_us(lambda: verifier.open(stream, next(sealed)), calls, REPEATS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20000, help="messages per round")
    args = parser.parse_args()
    body = json.dumps(messages.telemetry("drone01"))
    drone = new_hmac_key("drone01")
    seal, open_ = _seal_and_open_us(
        Signer(drone), Verifier({drone.key_id: drone}, 30_000), "telemetry", body, args.messages
    )
    decode = per_call_us(lambda: intake.decode("telemetry", body), args.messages, REPEATS)
    ground = new_ed25519_key("ground")
    public = ground.public()
    beats = max(args.messages // 50, 1)
    beat = json.dumps({"source": "ground:1", "timestamp": 1})
    ed_seal, ed_open = _seal_and_open_us(
        Signer(ground), Verifier({public.key_id: public}, 30_000), "heartbeat", beat, beats
    )
    envelope = len(Signer(drone).seal("telemetry", body)) - len(body)
    print(f"telemetry, {len(body)} bytes (+{envelope} bytes of envelope), HMAC-SHA256")
    print(f"  seal (agent):              {seal:8.1f} us/message")
    print(f"  open = verify (bridge):    {open_:8.1f} us/message")
    print(f"  decode after it (intake):  {decode:8.1f} us/message")
    print(f"  CPU of verifying at 5,000 msg/s: {open_ * 5000 / 1e4:.1f} % of a core")
    print("ground heartbeat, Ed25519")
    print(f"  seal (bridge):             {ed_seal:8.1f} us/message")
    print(f"  open = verify (agent):     {ed_open:8.1f} us/message")


if __name__ == "__main__":
    main()
