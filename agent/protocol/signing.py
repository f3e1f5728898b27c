"""Sender-authenticated envelopes: every message between the ground and the drones is signed.

Plain DDS lets anyone on the network publish on any topic, so a message is trusted only once its
envelope verifies: who signed it (a key id the receiver holds a key for), that its bytes are the
signed ones, and that it is fresh and not seen before. The envelope is one header line before the
JSON body::

    FD1 <keyId> <stream> <seq> <signature>\\n<body>

* ``keyId`` names the key (``drone01@1``); a receiver holds keys for the senders it trusts only.
* ``stream`` names what the message is (``telemetry``, ``status``, ``sensor.temperature``,
  ``command``, ``heartbeat``): the receiver requires the kind it expects on that topic, so a signed
  heartbeat replayed on the command topic is refused, and each stream has its own sequence.
* ``seq`` is the sender's clock in microseconds since the Unix epoch, strictly increasing per
  stream: a receiver accepts a stream's ``seq`` only above the last it accepted (a replay, even of
  a signed message, is refused) and within its window of its own clock (a message recorded and
  played back later is refused even after the receiver restarted and forgot the last ``seq``).
* ``signature`` (base64url, unpadded) covers ``FD1 <keyId> <stream> <seq>\\n<body>``: HMAC-SHA256
  with a drone's secret key (drone to ground, and the commands of the ground to that drone: cheap
  enough for telemetry at thousands of messages a second), or Ed25519 with the ground's key for
  what the ground broadcasts to every drone (its heartbeat: a drone holds only the ground's
  public key, so no drone can forge it for another).

Verification comes before anything reads the body; each refusal has a reason, counted by the
receivers: ``unsigned``, ``bad_envelope``, ``unknown_key``, ``wrong_stream``, ``bad_signature``,
``stale``, ``replayed``, ``too_many_streams``. Framework-free: the agent and the ground both use it.
"""

from __future__ import annotations

import base64
import binascii
import hmac
import re
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

MAGIC = "FD1"
_MAGIC_BYTES = b"FD1 "
#: Key ids: a drone id (``schemas.DRONE_ID_CHARS``), "@" and a generation, or the ground's.
KEY_ID_PATTERN = r"[A-Za-z0-9_.-]{1,64}@[A-Za-z0-9_.-]{1,32}"
_STREAM_PATTERN = r"[a-z][a-z0-9_]{0,31}(?:\.[a-z0-9_]{1,32})?"
#: The envelope line, as bytes (anything not ASCII fails it): one match instead of a split and
#: four checks, on the path every telemetry message takes.
_HEADER = re.compile(
    rf"{MAGIC} ({KEY_ID_PATTERN}) ({_STREAM_PATTERN}) ([0-9]{{1,19}}) ([A-Za-z0-9_-]{{2,128}})".encode()
)
#: The envelope line is at most this long (the body's own limit comes on top).
MAX_HEADER_BYTES = 512
#: Streams one key may use at most: a drone signs a handful (telemetry, status, one per sensor).
MAX_STREAMS_PER_KEY = 16


class Refused(Exception):
    """A message whose envelope does not verify; ``reason`` is the counter name."""

    def __init__(self, reason: str, detail: str, key_id: str | None = None):
        self.reason = reason
        self.detail = detail
        self.key_id = key_id
        super().__init__(f"{reason}: {detail}")


def b64encode(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).rstrip(b"=").decode("ascii")


_BASE64URL = re.compile(r"[A-Za-z0-9_-]*")


def b64decode(text: str) -> bytes:
    """Unpadded base64url, strictly (the stdlib's decoder skips what is not base64); raises
    ValueError."""
    if not _BASE64URL.fullmatch(text):
        raise ValueError("not base64url: a character outside A-Z a-z 0-9 - _")
    return _unpadded(text.encode())


def _unpadded(text: bytes) -> bytes:
    """Base64url of characters already known to be of its alphabet; raises ValueError."""
    try:
        return base64.urlsafe_b64decode(text + b"=" * (-len(text) % 4))
    except (binascii.Error, ValueError) as exc:
        raise ValueError(f"not base64url: {exc}") from None


class SigningKey(Protocol):
    # Read-only members: the keys are frozen dataclasses.
    @property
    def key_id(self) -> str: ...

    def sign(self, data: bytes) -> bytes: ...


class VerifyKey(Protocol):
    @property
    def key_id(self) -> str: ...

    #: Who the key speaks for: a drone id, or "ground".
    @property
    def owner(self) -> str: ...

    def verify(self, signature: bytes, data: bytes) -> bool: ...


@dataclass(frozen=True)
class HmacKey:
    """A drone's secret (at least 32 bytes): signs and verifies with HMAC-SHA256."""

    key_id: str
    owner: str
    secret: bytes
    #: The HMAC keyed once; each message copies it. ``hmac.digest`` keys a new one per call
    #: (with OpenSSL 3 it also fetches the algorithm): ~5.5 us a message against ~3.4 us, on the
    #: path of every telemetry message the bridge verifies.
    _keyed: hmac.HMAC = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_keyed", hmac.new(self.secret, digestmod="sha256"))

    def _mac(self, data: bytes) -> bytes:
        mac = self._keyed.copy()  # thread-safe: the agent signs from two threads
        mac.update(data)
        return mac.digest()

    def sign(self, data: bytes) -> bytes:
        return self._mac(data)

    def verify(self, signature: bytes, data: bytes) -> bool:
        return hmac.compare_digest(self._mac(data), signature)


@dataclass(frozen=True)
class Ed25519SigningKey:
    """The ground's private key (its 32-byte seed)."""

    key_id: str
    owner: str
    seed: bytes

    def sign(self, data: bytes) -> bytes:
        return _ed25519_private(self.seed).sign(data)

    def public(self) -> Ed25519VerifyKey:
        from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

        raw = _ed25519_private(self.seed).public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
        return Ed25519VerifyKey(self.key_id, self.owner, raw)


@dataclass(frozen=True)
class Ed25519VerifyKey:
    """The ground's public key, as every drone holds it."""

    key_id: str
    owner: str
    public_key: bytes

    def verify(self, signature: bytes, data: bytes) -> bool:
        from cryptography.exceptions import InvalidSignature
        from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

        try:
            Ed25519PublicKey.from_public_bytes(self.public_key).verify(signature, data)
        except InvalidSignature:
            return False
        return True


def _ed25519_private(seed: bytes) -> Ed25519PrivateKey:
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    return Ed25519PrivateKey.from_private_bytes(seed)


def now_us() -> int:
    return time.time_ns() // 1000


class Signer:
    """Wraps bodies in envelopes signed with one key; thread-safe (the agent signs telemetry on
    its timer and statuses on its command thread)."""

    def __init__(self, key: SigningKey, clock_us: Callable[[], int] = now_us):
        self.key = key
        self._clock_us = clock_us
        self._lock = threading.Lock()
        self._last: dict[str, int] = {}

    def _next_seq(self, stream: str) -> int:
        with self._lock:
            seq = max(self._clock_us(), self._last.get(stream, 0) + 1)
            self._last[stream] = seq
            return seq

    def seal(self, stream: str, body: str) -> str:
        """The envelope of ``body`` on ``stream``: what is published."""
        return self.seal_bytes(stream, body.encode()).decode()

    def seal_bytes(self, stream: str, body: bytes) -> bytes:
        head = f"{MAGIC} {self.key.key_id} {stream} {self._next_seq(stream)}".encode()
        signature = self.key.sign(b"%s\n%s" % (head, body))
        return b"%s %s\n%s" % (head, b64encode(signature).encode(), body)


@dataclass(frozen=True)
class Opened:
    """A verified message: who signed it and the body (still to be parsed)."""

    key: VerifyKey
    stream: str
    seq: int
    body: bytes


KeyLookup = Callable[[str], "VerifyKey | None"]


class Verifier:
    """Checks envelopes against the keys ``lookup`` knows, keeping each stream's last ``seq``.

    Not thread-safe: one thread verifies (the agent's command thread, the bridge's ingest thread).
    ``window_ms`` bounds how far a message's ``seq`` may be from the receiver's clock (0: no bound,
    only the per-stream order)."""

    def __init__(
        self,
        lookup: KeyLookup | Mapping[str, VerifyKey],
        window_ms: int,
        clock_us: Callable[[], int] = now_us,
    ):
        self._lookup: KeyLookup = lookup.get if isinstance(lookup, Mapping) else lookup
        self.window_us = window_ms * 1000
        self._clock_us = clock_us
        #: key id -> stream -> last accepted seq; only keys that verified are ever in it.
        self._last: dict[str, dict[str, int]] = {}

    def open(self, kind: str, data: bytes | str) -> Opened:
        """The verified envelope of ``data`` expected on a topic of ``kind``, or :class:`Refused`."""
        raw = data.encode() if isinstance(data, str) else data
        if not raw.startswith(_MAGIC_BYTES):
            raise Refused("unsigned", f"no {MAGIC} envelope: {bytes(raw[:40])!r}")
        end = raw.find(b"\n", 0, MAX_HEADER_BYTES)
        if end < 0:
            raise Refused("bad_envelope", f"no end of the envelope line within {MAX_HEADER_BYTES} bytes")
        header = _HEADER.fullmatch(raw, 0, end)
        if header is None:
            line = bytes(raw[: min(end, 160)])
            raise Refused("bad_envelope", f"not 'FD1 <keyId> <stream> <seq> <signature>': {line!r}")
        key_id, stream, seq_text = (header[i].decode() for i in (1, 2, 3))
        if stream != kind and not stream.startswith(f"{kind}."):
            raise Refused("wrong_stream", f"a {stream!r} message on a {kind} topic", key_id)
        key = self._lookup(key_id)
        if key is None:
            raise Refused("unknown_key", f"no key {key_id!r} is provisioned", key_id)
        try:
            signature = _unpadded(header[4])  # its alphabet checked by _HEADER
        except ValueError as exc:
            raise Refused("bad_envelope", f"signature {exc}", key_id) from None
        body = raw[end + 1 :]
        signed = b"".join((raw[: header.start(4) - 1], b"\n", body))
        if not key.verify(signature, signed):
            raise Refused("bad_signature", f"the signature of {key_id} does not match the message", key_id)
        seq = int(seq_text)
        if self.window_us:
            offset_us = seq - self._clock_us()
            if abs(offset_us) > self.window_us:
                raise Refused(
                    "stale",
                    f"signed {-offset_us / 1e6:.1f} s ago by the receiver's clock (window "
                    f"{self.window_us / 1e6:g} s)",
                    key_id,
                )
        streams = self._last.setdefault(key_id, {})
        last = streams.get(stream)
        if last is not None and seq <= last:
            raise Refused("replayed", f"{stream} seq {seq} not after the last accepted {last}", key_id)
        if last is None and len(streams) >= MAX_STREAMS_PER_KEY:
            raise Refused("too_many_streams", f"{key_id} already uses {len(streams)} streams", key_id)
        streams[stream] = seq
        return Opened(key, stream, seq, bytes(body))


def body_of(data: str) -> str:
    """The body of an envelope without checking it: for tools and tests that only read messages
    (never to act on one)."""
    if data.startswith(f"{MAGIC} "):
        return data.split("\n", 1)[1] if "\n" in data else ""
    return data
