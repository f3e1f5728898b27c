"""Key files and the keystore: private modes, rotation with two valid keys, clear errors."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from agent.protocol.keystore import KeyFileError, Keystore, read_key_file
from agent.protocol.signing import HmacKey


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_every_key_file_and_the_keystore_are_private(tmp_path: Path) -> None:
    keystore = Keystore(tmp_path / "keys")
    keystore.ensure_ground_key()
    keystore.create_drone_key("drone01")
    assert _mode(keystore.ground_key) == 0o600
    assert _mode(keystore.drone_key("drone01")) == 0o600
    assert _mode(keystore.ground_pub) == 0o600
    assert _mode(keystore.root) == 0o700
    assert "ed25519-public" in keystore.ground_pub.read_text()
    assert [k.key_id for k in read_key_file(keystore.ground_pub, "ground")] == ["ground@1"]


def test_a_drone_is_admitted_once_then_rotated_with_both_keys_valid_then_retired(tmp_path: Path) -> None:
    keystore = Keystore(tmp_path)
    first = keystore.create_drone_key("drone01")
    with pytest.raises(KeyFileError, match="already has a key; rotate it"):
        keystore.create_drone_key("drone01")
    second = keystore.rotate_drone_key("drone01")
    assert [k.key_id for k in keystore.drone_keys("drone01")] == ["drone01@2", "drone01@1"]  # new one signs
    assert second.secret != first.secret
    keystore.retire_drone_key("drone01", "drone01@1")
    assert keystore.drone_keys("drone01") == [second]
    with pytest.raises(KeyFileError, match="the only key"):
        keystore.retire_drone_key("drone01", "drone01@2")
    with pytest.raises(KeyFileError, match="no key 'drone01@9'"):
        keystore.retire_drone_key("drone01", "drone01@9")
    keystore.revoke_drone("drone01")
    with pytest.raises(KeyFileError, match="cannot read"):
        keystore.drone_keys("drone01")


def test_the_ground_key_rotates_and_both_public_keys_are_published(tmp_path: Path) -> None:
    keystore = Keystore(tmp_path)
    keystore.ensure_ground_key()
    keystore.rotate_ground_key()
    assert [k.key_id for k in read_key_file(keystore.ground_pub, "ground")] == ["ground@2", "ground@1"]
    keystore.retire_ground_key("ground@1")
    assert [k.key_id for k in read_key_file(keystore.ground_pub, "ground")] == ["ground@2"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "holds no key"),
        ("# only a comment\n", "holds no key"),
        ("drone01@1 hmac-sha256\n", ":1: expected '<keyId> <algorithm> <base64url key>'"),
        ("drone01 hmac-sha256 AAAA\n", "is not a key id"),
        ("drone01@1 hmac-sha256 AAAA\n", "needs 32 bytes, not 3"),
        ("drone01@1 hmac-sha1 " + "A" * 43 + "\n", "unknown algorithm 'hmac-sha1'"),
        (
            "drone01@1 hmac-sha256 " + "A" * 43 + "\n" * 2 + "drone01@1 hmac-sha256 " + "B" * 43,
            "listed twice",
        ),
        ("drone01@1 hmac-sha256 !!!!\n", "not base64url"),
    ],
)
def test_a_bad_key_file_is_refused_naming_the_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "drone01.key"
    path.write_text(text)
    with pytest.raises(KeyFileError, match=message) as info:
        read_key_file(path, "drone01")
    assert str(path) in str(info.value)


def test_a_key_file_reads_back_what_was_written(tmp_path: Path) -> None:
    keystore = Keystore(tmp_path)
    key = keystore.create_drone_key("drone-7.b")
    assert keystore.drone_keys("drone-7.b") == [key]
    assert isinstance(key, HmacKey) and len(key.secret) == 32


def test_a_drone_id_that_is_no_drone_id_names_no_file(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="not a drone id"):
        Keystore(tmp_path).drone_key("../ground")
