"""Envelopes: what verifies, and every reason a message is refused before its body is read."""

from __future__ import annotations

import pytest

from agent.protocol.keystore import new_ed25519_key, new_hmac_key
from agent.protocol.signing import MAX_STREAMS_PER_KEY, HmacKey, Refused, Signer, Verifier

BODY = '{"droneId":"drone01","timestamp":1}'


class Clock:
    def __init__(self, us: int = 1_800_000_000_000_000):
        self.us = us

    def __call__(self) -> int:
        return self.us


@pytest.fixture
def clock() -> Clock:
    return Clock()


def _pair(clock: Clock, window_ms: int = 10_000) -> tuple[Signer, Verifier]:
    key = new_hmac_key("drone01")
    return Signer(key, clock), Verifier({key.key_id: key}, window_ms, clock)


def _refusal(verifier: Verifier, kind: str, data: str | bytes) -> str:
    with pytest.raises(Refused) as info:
        verifier.open(kind, data)
    return info.value.reason


def test_a_sealed_message_opens_to_its_body_and_signer(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    opened = verifier.open("telemetry", signer.seal("telemetry", BODY))
    assert opened.body == BODY.encode()
    assert (opened.key.owner, opened.key.key_id, opened.stream) == ("drone01", "drone01@1", "telemetry")


def test_a_body_holding_newlines_and_any_text_round_trips(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    body = '{"a": "line\\nbreak", "b": "\u00e9\U0001f681"}\n'
    assert verifier.open("status", signer.seal("status", body)).body.decode() == body


def test_the_ground_signs_its_heartbeat_with_ed25519_and_drones_verify_with_the_public_key(
    clock: Clock,
) -> None:
    ground = new_ed25519_key("ground")
    public = ground.public()
    sealed = Signer(ground, clock).seal("heartbeat", '{"source":"g","timestamp":1}')
    assert Verifier({public.key_id: public}, 10_000, clock).open("heartbeat", sealed).key.owner == "ground"
    forged = Signer(new_ed25519_key("ground"), clock).seal("heartbeat", '{"source":"g","timestamp":1}')
    assert _refusal(Verifier({public.key_id: public}, 10_000, clock), "heartbeat", forged) == "bad_signature"


@pytest.mark.parametrize(
    "data, reason",
    [
        (BODY, "unsigned"),
        ("", "unsigned"),
        ("FD1 drone01@1 telemetry 1 sig", "bad_envelope"),  # no end of line
        ("FD1 drone01@1 telemetry 1\n{}", "bad_envelope"),  # 4 fields
        ("FD1 drone01@1 telemetry 1 a b\n{}", "bad_envelope"),
        ("FD1 drone01 telemetry 1 AAAA\n{}", "bad_envelope"),  # key id without generation
        ("FD1 drone01@1 telemetry -1 AAAA\n{}", "bad_envelope"),
        ("FD1 drone01@1 Telemetry 1 AAAA\n{}", "bad_envelope"),
        ("FD1 drone01@1 telemetry 1 A\n{}", "bad_envelope"),  # not base64url
        ("FD1 drone01@1 command 1 AAAA\n{}", "wrong_stream"),
        ("FD1 drone02@1 telemetry 1 AAAA\n{}", "unknown_key"),
        ("FD1 drone01@1 telemetry 1 AAAA\n{}", "bad_signature"),
    ],
)
def test_what_does_not_verify_is_refused_with_its_reason(clock: Clock, data: str, reason: str) -> None:
    assert _refusal(_pair(clock)[1], "telemetry", data) == reason


def test_a_changed_body_key_id_stream_or_seq_breaks_the_signature(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    sealed = signer.seal("telemetry", BODY)
    head, body = sealed.split("\n", 1)
    assert _refusal(verifier, "telemetry", f"{head}\n{body.replace('1', '2')}") == "bad_signature"
    magic, key_id, stream, seq, signature = head.split(" ")
    later = f"{magic} {key_id} {stream} {int(seq) + 1} {signature}\n{body}"
    assert _refusal(verifier, "telemetry", later) == "bad_signature"
    other = f"{magic} {key_id} telemetry.x {seq} {signature}\n{body}"
    assert _refusal(verifier, "telemetry", other) == "bad_signature"


def test_a_replay_is_refused_even_of_a_valid_message_and_order_is_per_stream(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    first = signer.seal("telemetry", BODY)
    status = signer.seal("status", BODY)
    second = signer.seal("telemetry", BODY)
    verifier.open("telemetry", first)
    verifier.open("telemetry", second)
    assert _refusal(verifier, "telemetry", first) == "replayed"
    assert _refusal(verifier, "telemetry", second) == "replayed"
    verifier.open("status", status)  # older than ``second``, but a stream of its own


def test_a_message_outside_the_window_of_the_receivers_clock_is_stale(clock: Clock) -> None:
    signer, verifier = _pair(clock, window_ms=10_000)
    old = signer.seal("telemetry", BODY)
    clock.us += 10_001_000
    assert _refusal(verifier, "telemetry", old) == "stale"  # a receiver restarted later forgot nothing
    ahead = Signer(signer.key, Clock(clock.us + 10_001_000))  # a sender whose clock runs ahead
    assert _refusal(verifier, "telemetry", ahead.seal("telemetry.x", BODY)) == "stale"


def test_the_sequence_is_strictly_increasing_even_when_the_clock_is_not(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    messages = [signer.seal("telemetry", BODY) for _ in range(5)]  # the same microsecond
    assert [verifier.open("telemetry", m).seq for m in messages] == [clock.us + i for i in range(5)]


def test_one_key_may_use_a_bounded_number_of_streams(clock: Clock) -> None:
    signer, verifier = _pair(clock)
    for i in range(MAX_STREAMS_PER_KEY):
        verifier.open("sensor", signer.seal(f"sensor.s{i}", BODY))
    assert _refusal(verifier, "sensor", signer.seal("sensor.one_more", BODY)) == "too_many_streams"


def test_a_window_of_zero_checks_only_the_order(clock: Clock) -> None:
    signer, verifier = _pair(clock, window_ms=0)
    old = signer.seal("telemetry", BODY)
    clock.us += 3_600 * 10**6
    assert verifier.open("telemetry", old).body == BODY.encode()


def test_a_drone_key_signs_with_hmac_sha256_as_rfc_4231_gives_it() -> None:
    # RFC 4231, test case 6: a key longer than SHA-256's block, hashed first. The key is keyed
    # once and copied per message; a reused key must give every message its own MAC.
    key = HmacKey("d@1", "d", b"\xaa" * 131)
    data = b"Test Using Larger Than Block-Size Key - Hash Key First"
    expected = bytes.fromhex("60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54")
    assert key.sign(b"another message first") != expected
    assert key.sign(data) == expected
    assert key.verify(expected, data)
    assert not key.verify(expected, data + b"!")
