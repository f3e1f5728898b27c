"""Key files and the keystore directory: where the keys of :mod:`agent.protocol.signing` live.

A key file holds one key per line, ``<keyId> <algorithm> <base64url key>`` (``#`` starts a
comment); the first line is the key that signs, every line is a key that verifies, so that two
keys are valid while one replaces the other. Algorithms: ``hmac-sha256`` (a drone's secret, 32
random bytes), ``ed25519`` (the ground's private seed), ``ed25519-public`` (the ground's public
key, which every drone holds). A keystore directory, as the ground and the launcher use it::

    <keystore>/ground.key           the ground's Ed25519 private key(s), mode 0600
    <keystore>/ground.pub           their public keys: copy to every drone (0600 like the rest: it
                                    is no secret, but lives among them)
    <keystore>/drones/<droneId>.key each drone's secret(s), mode 0600: copy to that drone only

A drone the ground holds no key for is not part of the fleet: its messages are refused before
they are read (docs/deployment.md: provisioning, rotation).
"""

from __future__ import annotations

import os
import re
import secrets
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from agent.protocol.schemas import DRONE_ID_PATTERN
from agent.protocol.signing import (
    KEY_ID_PATTERN,
    Ed25519SigningKey,
    Ed25519VerifyKey,
    HmacKey,
    b64decode,
    b64encode,
)

GROUND = "ground"
HMAC = "hmac-sha256"
ED25519 = "ed25519"
ED25519_PUBLIC = "ed25519-public"
#: Shortest drone secret accepted: HMAC-SHA256's own block of security.
MIN_SECRET_BYTES = 32
_KEY_ID = re.compile(KEY_ID_PATTERN)
_DRONE_ID = re.compile(DRONE_ID_PATTERN)

Key = HmacKey | Ed25519SigningKey | Ed25519VerifyKey
K = TypeVar("K", HmacKey, Ed25519SigningKey, Ed25519VerifyKey)


class KeyFileError(ValueError):
    """A key file that cannot be used; the message names the file and the line."""


def read_key_file(path: Path, owner: str) -> list[Key]:
    """The keys of ``path``, signing key first; raises :class:`KeyFileError` (missing file too)."""
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise KeyFileError(f"{path}: cannot read the key file: {exc}") from None
    keys: list[Key] = []
    for number, text_line in enumerate(text.splitlines(), 1):
        line = text_line.split("#", 1)[0].strip()
        if line:
            keys.append(_parse_line(line, owner, f"{path}:{number}"))
    if not keys:
        raise KeyFileError(f"{path}: holds no key")
    ids = [k.key_id for k in keys]
    if len(set(ids)) != len(ids):
        raise KeyFileError(f"{path}: a key id is listed twice: {', '.join(ids)}")
    return keys


_ALGORITHMS: dict[type, str] = {HmacKey: HMAC, Ed25519SigningKey: ED25519, Ed25519VerifyKey: ED25519_PUBLIC}


def read_keys_of(path: Path, owner: str, cls: type[K]) -> list[K]:
    """The keys of ``path``, all of type ``cls`` (a drone's file holds secrets only, ``ground.pub``
    public keys only); raises :class:`KeyFileError`."""
    keys = read_key_file(path, owner)
    if not all(isinstance(k, cls) for k in keys):
        raise KeyFileError(f"{path}: must hold {_ALGORITHMS[cls]} keys only")
    return keys  # type: ignore[return-value]


def _parse_line(line: str, owner: str, where: str) -> Key:
    parts = line.split()
    if len(parts) != 3:
        raise KeyFileError(f"{where}: expected '<keyId> <algorithm> <base64url key>'")
    key_id, algorithm, encoded = parts
    if not _KEY_ID.fullmatch(key_id):
        raise KeyFileError(f"{where}: {key_id!r} is not a key id (<name>@<generation>)")
    try:
        material = b64decode(encoded)
    except ValueError as exc:
        raise KeyFileError(f"{where}: the key is {exc}") from None
    if algorithm == HMAC:
        if len(material) < MIN_SECRET_BYTES:
            raise KeyFileError(
                f"{where}: an {HMAC} secret needs {MIN_SECRET_BYTES} bytes, not {len(material)}"
            )
        return HmacKey(key_id, owner, material)
    if algorithm in (ED25519, ED25519_PUBLIC):
        if len(material) != 32:
            raise KeyFileError(f"{where}: an {algorithm} key is 32 bytes, not {len(material)}")
        cls = Ed25519SigningKey if algorithm == ED25519 else Ed25519VerifyKey
        return cls(key_id, owner, material)
    raise KeyFileError(f"{where}: unknown algorithm {algorithm!r} ({HMAC}, {ED25519}, {ED25519_PUBLIC})")


def key_line(key: Key) -> str:
    if isinstance(key, HmacKey):
        return f"{key.key_id} {HMAC} {b64encode(key.secret)}"
    if isinstance(key, Ed25519SigningKey):
        return f"{key.key_id} {ED25519} {b64encode(key.seed)}"
    return f"{key.key_id} {ED25519_PUBLIC} {b64encode(key.public_key)}"


def write_key_file(path: Path, keys: Iterable[Key]) -> None:
    """Write ``keys`` to ``path`` atomically (a reader sees the old file or the new one), created
    0600 from the start: a secret is never readable by others, not even for a moment."""
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as out:
            out.write("".join(f"{key_line(k)}\n" for k in keys))
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def next_key_id(owner: str, existing: Iterable[Key]) -> str:
    """``<owner>@<n>``, ``n`` one more than the highest numeric generation so far."""
    generations = [int(g) for k in existing if (g := k.key_id.rpartition("@")[2]).isdigit()]
    return f"{owner}@{max(generations, default=0) + 1}"


def new_hmac_key(owner: str, existing: Iterable[Key] = ()) -> HmacKey:
    return HmacKey(next_key_id(owner, existing), owner, secrets.token_bytes(MIN_SECRET_BYTES))


def new_ed25519_key(owner: str, existing: Iterable[Key] = ()) -> Ed25519SigningKey:
    return Ed25519SigningKey(next_key_id(owner, existing), owner, secrets.token_bytes(32))


@dataclass(frozen=True)
class Keystore:
    """The keystore directory of the ground (and of the launcher's simulated fleet)."""

    root: Path

    @property
    def ground_key(self) -> Path:
        return self.root / "ground.key"

    @property
    def ground_pub(self) -> Path:
        return self.root / "ground.pub"

    def drone_key(self, drone_id: str) -> Path:
        if not _DRONE_ID.search(drone_id):
            raise KeyFileError(f"{drone_id!r} is not a drone id")
        return self.root / "drones" / f"{drone_id}.key"

    def ensure_ground_key(self) -> list[Ed25519SigningKey]:
        """The ground's keys, created (with ``ground.pub``) when there are none yet."""
        if not self.ground_key.exists():
            self.root.mkdir(mode=0o700, parents=True, exist_ok=True)
            self._write_ground([new_ed25519_key(GROUND)])
        return read_keys_of(self.ground_key, GROUND, Ed25519SigningKey)

    def _write_ground(self, keys: list[Ed25519SigningKey]) -> None:
        write_key_file(self.ground_key, keys)
        write_key_file(self.ground_pub, [k.public() for k in keys])

    def rotate_ground_key(self) -> Ed25519SigningKey:
        """A new ground key, listed first (it signs from the bridge's next start); the previous
        one stays until :meth:`retire_ground_key`."""
        keys = self.ensure_ground_key()
        key = new_ed25519_key(GROUND, keys)
        self._write_ground([key, *keys])
        return key

    def retire_ground_key(self, key_id: str) -> None:
        self._write_ground(_without(self.ensure_ground_key(), key_id, self.ground_key))

    def drone_keys(self, drone_id: str) -> list[HmacKey]:
        return read_keys_of(self.drone_key(drone_id), drone_id, HmacKey)

    def create_drone_key(self, drone_id: str) -> HmacKey:
        """Admit a drone: its first key. Refused when it already has one (use rotate)."""
        path = self.drone_key(drone_id)
        if path.exists():
            raise KeyFileError(f"{path}: {drone_id} already has a key; rotate it instead")
        key = new_hmac_key(drone_id)
        write_key_file(path, [key])
        return key

    def ensure_drone_key(self, drone_id: str) -> list[HmacKey]:
        if not self.drone_key(drone_id).exists():
            self.create_drone_key(drone_id)
        return self.drone_keys(drone_id)

    def rotate_drone_key(self, drone_id: str) -> HmacKey:
        """A new key listed first; the old ones stay valid until retired."""
        keys = self.drone_keys(drone_id)
        key = new_hmac_key(drone_id, keys)
        write_key_file(self.drone_key(drone_id), [key, *keys])
        return key

    def retire_drone_key(self, drone_id: str, key_id: str) -> None:
        path = self.drone_key(drone_id)
        write_key_file(path, _without(self.drone_keys(drone_id), key_id, path))

    def revoke_drone(self, drone_id: str) -> None:
        """Remove every key of a drone: the ground refuses its messages from now on."""
        path = self.drone_key(drone_id)
        if not path.exists():
            raise KeyFileError(f"{path}: {drone_id} has no key")
        path.unlink()


def _without(keys: list[K], key_id: str, path: Path) -> list[K]:
    kept = [k for k in keys if k.key_id != key_id]
    if len(kept) == len(keys):
        raise KeyFileError(f"{path}: no key {key_id!r} (keys: {', '.join(k.key_id for k in keys)})")
    if not kept:
        raise KeyFileError(f"{path}: {key_id} is the only key; create its successor first (rotate)")
    return kept
