"""The drone's side of message authentication (agent/protocol/signing.py).

The agent signs everything it publishes with its own key (the first line of ``keyFile``) and
accepts from the ground only what verifies before it is read: commands signed with one of its own
keys (the ground holds them too), heartbeats signed with one of the ground's public keys
(``groundKeyFile``). So only the ground can command it, and only a verified command or heartbeat
tells it the ground is there: garbage on the topics never holds off the link-loss action.
"""

from __future__ import annotations

import logging
from collections import Counter
from pathlib import Path

from agent.protocol.keystore import GROUND, KeyFileError, read_keys_of
from agent.protocol.signing import Ed25519VerifyKey, HmacKey, Refused, Signer, Verifier, VerifyKey
from agent.ratelog import RateLimitedLog

log = logging.getLogger("agent.auth")

#: Who must have signed what the drone's nodes receive, by topic kind ("self": this drone's own
#: keys; a sensor node on the drone follows the drone's telemetry).
_SIGNED_BY = {"command": "self", "heartbeat": GROUND, "telemetry": "self"}


class AuthError(ValueError):
    """The agent's keys cannot be used; the message names the file."""


class AgentAuth:
    """Signs what the agent publishes and opens what it receives. :meth:`open` is called from
    the executor's thread only (both subscriptions), :meth:`seal` from any thread."""

    def __init__(
        self,
        drone_id: str,
        own_keys: list[HmacKey],
        ground_keys: list[Ed25519VerifyKey],
        window_ms: int,
    ):
        self.drone_id = drone_id
        #: Refusals by ``<reason>_<kind>``; the command core counts into the same (agent/node.py).
        self.counters: Counter[str] = Counter()
        self.signer = Signer(own_keys[0])
        self._own = {k.key_id for k in own_keys}
        known: list[VerifyKey] = [*own_keys, *ground_keys]
        self._verifier = Verifier({k.key_id: k for k in known}, window_ms)
        self._log = RateLimitedLog(log)

    @classmethod
    def load(
        cls, drone_id: str, key_file: Path | None, ground_key_file: Path | None, window_ms: int
    ) -> AgentAuth:
        """Read the key files named by the configuration; raises :class:`AuthError`."""
        if key_file is None or ground_key_file is None:
            named = (("keyFile", key_file), ("groundKeyFile", ground_key_file))
            missing = " and ".join(name for name, value in named if value is None)
            raise AuthError(
                f"{missing} not set: the ground refuses unsigned messages and the agent accepts only "
                "signed ones (docs/deployment.md, 'Message authentication')"
            )
        own = load_drone_keys(drone_id, key_file)
        try:
            ground = read_keys_of(ground_key_file, GROUND, Ed25519VerifyKey)
        except KeyFileError as exc:
            raise AuthError(str(exc)) from None
        overlap = {k.key_id for k in own} & {k.key_id for k in ground}
        if overlap:
            raise AuthError(f"{key_file}: key id {', '.join(sorted(overlap))} is also the ground's")
        return cls(drone_id, own, ground, window_ms)

    def seal(self, stream: str, body: str) -> str:
        return self.signer.seal(stream, body)

    def open(self, kind: str, data: str) -> str | None:
        """The body of a verified ``kind`` message ("command", "heartbeat"), or None: refused,
        counted (``<reason>_<kind>``) and logged at most every few seconds per reason."""
        signed_by = _SIGNED_BY[kind]
        if signed_by == "self" and not self._addressed_here(data):
            self.counters["other_drone"] += 1  # another drone's key: not ours to check nor log
            return None
        try:
            opened = self._verifier.open(kind, data)
            owner = self.drone_id if signed_by == "self" else signed_by
            if opened.key.owner != owner:
                raise Refused("key_mismatch", f"a {kind} signed by {opened.key.key_id}", opened.key.key_id)
        except Refused as exc:
            self.counters[f"{exc.reason}_{kind}"] += 1
            line = f"{self.drone_id} - Refused a {kind}: {exc}"
            self._log.log(logging.WARNING, f"{kind}.{exc.reason}", line)
            return None
        return opened.body.decode()

    def _addressed_here(self, data: str) -> bool:
        """Whether an envelope names one of this drone's keys (or is no envelope at all, refused
        and counted by :meth:`open`): other drones' commands and telemetry share the topics."""
        header = data[:200].split(" ", 2)
        if len(header) < 3 or header[0] != "FD1":
            return True
        key_id = header[1]
        return key_id in self._own or key_id.rpartition("@")[0] == self.drone_id


def load_drone_keys(drone_id: str, key_file: Path) -> list[HmacKey]:
    """A drone's own keys, signing key first; raises :class:`AuthError`."""
    try:
        return read_keys_of(key_file, drone_id, HmacKey)
    except KeyFileError as exc:
        raise AuthError(str(exc)) from None
