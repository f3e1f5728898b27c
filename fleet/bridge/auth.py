"""The bridge's side of message authentication (agent/protocol/signing.py): which drones it knows,
what it accepts from them, how it signs what it sends them.

A drone is known when the keystore holds a key for it (``drones/<droneId>.key``: an admin
provisioned it, or the launcher did for its simulated fleet). Its file is read the first time one
of its key ids is seen and read again when it changes (:meth:`DroneKeyring.refresh`, from the
monitor's tick), so an admin admits, rotates or revokes a drone without restarting the bridge. A
message signed by no known key is refused before it is parsed: it never creates a fleet entry,
however many drone ids a publisher invents.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

from agent.protocol.keystore import KeyFileError, Keystore
from agent.protocol.signing import HmacKey, Opened, Refused, Signer, Verifier
from fleet.bridge.counters import RateLimitedLog

log = logging.getLogger("fleet.bridge.auth")

_FileSignature = tuple[int, int, int]


@dataclass
class _DroneFile:
    signature: _FileSignature | None
    keys: dict[str, HmacKey]


class DroneKeyring:
    """Drone keys by key id, loaded from the keystore on demand. One thread uses it (ingest)."""

    def __init__(self, keystore: Keystore):
        self.keystore = keystore
        self._keys: dict[str, HmacKey] = {}
        self._files: dict[str, _DroneFile] = {}
        #: The key each drone last signed with: commands to it are signed with the same one, so a
        #: drone that still has only its old key during a rotation keeps obeying.
        self._heard: dict[str, str] = {}
        self._errors = RateLimitedLog(log)

    def lookup(self, key_id: str) -> HmacKey | None:
        key = self._keys.get(key_id)
        if key is None:
            self._load(key_id.rpartition("@")[0])
            key = self._keys.get(key_id)
        return key

    def refresh(self) -> None:
        """Read again the files that changed since they were read (rotated, retired, revoked)."""
        for drone_id in list(self._files):
            self._load(drone_id)

    def _load(self, drone_id: str) -> None:
        try:
            path = self.keystore.drone_key(drone_id)
            st = os.stat(path)
            signature: _FileSignature | None = (st.st_mtime_ns, st.st_size, st.st_ino)
        except KeyFileError:
            return
        except FileNotFoundError:
            signature = None
        known = self._files.get(drone_id)
        if known is not None and known.signature == signature:
            return
        if known is None and signature is None:
            return  # no file, nothing remembered: an unknown drone costs one stat
        keys: dict[str, HmacKey] = {}
        if signature is not None:
            try:
                keys = {k.key_id: k for k in self.keystore.drone_keys(drone_id)}
            except KeyFileError as exc:
                self._errors.log(logging.ERROR, drone_id, f"{drone_id} - its key file is refused: {exc}")
        for key_id in known.keys if known is not None else ():
            self._keys.pop(key_id, None)
        self._keys.update(keys)
        if keys:
            self._files[drone_id] = _DroneFile(signature, keys)
        else:
            self._files.pop(drone_id, None)
            self._heard.pop(drone_id, None)
        if known is not None:
            log.warning("%s - keys now %s", drone_id, ", ".join(keys) or "none: its messages are refused")

    def heard(self, drone_id: str, key_id: str) -> None:
        self._heard[drone_id] = key_id

    def signing_key(self, drone_id: str) -> HmacKey | None:
        """The key that signs commands to ``drone_id``: the one it last used, else its first."""
        self._load(drone_id)
        entry = self._files.get(drone_id)
        if entry is None:
            return None
        heard = self._heard.get(drone_id)
        if heard is not None and heard in entry.keys:
            return entry.keys[heard]
        return next(iter(entry.keys.values()))


class BridgeAuth:
    """Opens the drones' messages and seals the commands to them."""

    def __init__(self, keystore: Keystore, window_ms: int):
        self.keyring = DroneKeyring(keystore)
        self._verifier = Verifier(self.keyring.lookup, window_ms)
        self._signers: dict[str, Signer] = {}
        #: Each ground key signs a heartbeat: during a rotation every drone hears one it knows.
        self.heartbeat_signers = [Signer(k) for k in keystore.ensure_ground_key()]

    def open(self, kind: str, data: bytes) -> Opened:
        """The verified envelope of a drone's message, or :class:`Refused`."""
        return self._verifier.open(kind, data)

    def accepted(self, opened: Opened, drone_id: str) -> None:
        """The message's body names ``drone_id``: refuse it unless the key is that drone's."""
        if opened.key.owner != drone_id:
            raise Refused(
                "key_mismatch", f"{drone_id}'s message signed by {opened.key.key_id}", opened.key.key_id
            )
        self.keyring.heard(drone_id, opened.key.key_id)

    def seal_command(self, drone_id: str, payload: str) -> str | None:
        """The command's envelope, or None when the drone has no key (any more)."""
        key = self.keyring.signing_key(drone_id)
        if key is None:
            return None
        signer = self._signers.get(key.key_id)
        if signer is None:
            signer = self._signers[key.key_id] = Signer(key)
        return signer.seal("command", payload)
