"""``manage.py drone_key``: an admin's admission, rotation, retirement and revocation of drone keys,
and the ground key's rotation, in the bridge's keystore (``FLEETDECK_KEYSTORE``)."""

from __future__ import annotations

from io import StringIO
from pathlib import Path

import pytest
from django.core.management import CommandError, call_command

from agent.protocol.keystore import Keystore, read_key_file


@pytest.fixture
def keystore(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Keystore:
    monkeypatch.setenv("FLEETDECK_KEYSTORE", str(tmp_path / "keys"))
    return Keystore(tmp_path / "keys")


def _run(*args: str) -> str:
    out = StringIO()
    call_command("drone_key", *args, stdout=out)
    return out.getvalue().strip()


def test_a_drone_is_admitted_rotated_retired_and_revoked(keystore: Keystore) -> None:
    assert _run("create", "drone07") == (
        f"drone07 admitted with key drone07@1: copy {keystore.drone_key('drone07')} to the drone (mode 0600)"
    )
    with pytest.raises(CommandError, match="already has a key; rotate it instead"):
        _run("create", "drone07")
    assert "new key drone07@2, the old ones still valid" in _run("rotate", "drone07")
    assert _run("list", "drone07") == "drone07@2 drone07@1"
    assert _run("retire", "drone07", "drone07@1") == "drone07: key drone07@1 no longer accepted"
    with pytest.raises(CommandError, match="the only key"):
        _run("retire", "drone07", "drone07@2")
    assert "every key removed" in _run("revoke", "drone07")
    with pytest.raises(CommandError, match="has no key"):
        _run("revoke", "drone07")


def test_the_ground_key_is_rotated_then_its_predecessor_retired(keystore: Keystore) -> None:
    assert _run("ground-rotate") == f"new ground key ground@2; copy {keystore.ground_pub} to every drone"
    assert [k.key_id for k in read_key_file(keystore.ground_pub, "ground")] == ["ground@2", "ground@1"]
    _run("ground-retire", "ground@1")
    assert [k.key_id for k in read_key_file(keystore.ground_key, "ground")] == ["ground@2"]


@pytest.mark.parametrize(
    "args, message",
    [
        (("create",), "name the drone"),
        (("retire", "drone07"), "name the key id"),
        (("create", "../x"), "not a drone id"),
    ],
)
def test_a_bad_request_is_refused_naming_what_is_wrong(
    keystore: Keystore, args: tuple[str, ...], message: str
) -> None:
    if args[0] == "retire":
        _run("create", "drone07")
    with pytest.raises(CommandError, match=message):
        _run(*args)
