"""``manage.py drone_key``: admit a drone, rotate or retire its keys, revoke it; the ground's key.

Keys live in the bridge's keystore (``FLEETDECK_KEYSTORE``, agent/protocol/keystore.py); the
running bridge notices a changed drone key file within seconds, the ground key at its next start.
The steps around each action (what to copy to the drone, when) are in docs/deployment.md.
"""

from __future__ import annotations

from typing import Any

from django.core.management.base import BaseCommand, CommandError, CommandParser

from agent.protocol.keystore import KeyFileError, Keystore
from fleet.bridge.config import BridgeConfig

ACTIONS = ("create", "rotate", "retire", "revoke", "list", "ground-rotate", "ground-retire")


class Command(BaseCommand):
    help = "Manage the drones' keys (and the ground's) in the bridge's keystore."

    def add_arguments(self, parser: CommandParser) -> None:
        parser.add_argument(
            "action",
            choices=ACTIONS,
            help="create: admit a drone with its first key; rotate: add a new key (both valid); "
            "retire KEY_ID: stop accepting an old key; revoke: remove every key of the drone; list; "
            "ground-rotate / ground-retire KEY_ID: the same for the ground's signing key",
        )
        parser.add_argument("name", nargs="?", help="the drone id (a key id for ground-retire)")
        parser.add_argument("key_id", nargs="?", help="the key id to retire")

    def handle(self, *args: Any, **options: Any) -> None:
        keystore = Keystore(BridgeConfig.load().keystore)
        action, name, key_id = options["action"], options["name"], options["key_id"]
        try:
            self._run(keystore, action, name, key_id)
        except KeyFileError as exc:
            raise CommandError(str(exc)) from None

    def _run(self, keystore: Keystore, action: str, name: str | None, key_id: str | None) -> None:
        if action == "ground-rotate":
            ground_key = keystore.rotate_ground_key()
            self._say(f"new ground key {ground_key.key_id}; copy {keystore.ground_pub} to every drone")
            return
        if name is None:
            raise CommandError(f"{action}: name the {'key id' if action == 'ground-retire' else 'drone'}")
        if action == "ground-retire":
            keystore.retire_ground_key(name)
            self._say(f"retired ground key {name}; {keystore.ground_pub} updated")
            return
        path = keystore.drone_key(name)
        if action == "create":
            key = keystore.create_drone_key(name)
            self._say(f"{name} admitted with key {key.key_id}: copy {path} to the drone (mode 0600)")
        elif action == "rotate":
            key = keystore.rotate_drone_key(name)
            self._say(f"{name}: new key {key.key_id}, the old ones still valid: copy {path} to the drone")
        elif action == "retire":
            if key_id is None:
                raise CommandError("retire: name the key id to retire")
            keystore.retire_drone_key(name, key_id)
            self._say(f"{name}: key {key_id} no longer accepted")
        elif action == "revoke":
            keystore.revoke_drone(name)
            self._say(f"{name}: every key removed; the ground refuses its messages from now on")
        else:
            self._say(" ".join(k.key_id for k in keystore.drone_keys(name)))

    def _say(self, text: str) -> None:
        self.stdout.write(text)
