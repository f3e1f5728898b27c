"""The keystore of a test run: the ground's key and the drones' (agent/protocol/keystore.py).

One directory per test process, shared by the bridges it starts, the agents and the probes that
play a drone or the ground, so that each knows the others as a real deployment's parts do. A
drone gets its key the first time a test needs it; a test that needs an unknown drone uses an id
it never provisions.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from agent.protocol.keystore import Keystore
from agent.protocol.signing import Signer


@functools.cache
def run_keystore() -> Keystore:
    root = Path(tempfile.mkdtemp(prefix="fleetdeck-test-keys-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    keystore = Keystore(root)
    keystore.ensure_ground_key()
    return keystore


@functools.cache
def drone_signer(drone_id: str) -> Signer:
    """Signs as ``drone_id`` (or, for commands, as the ground to it), with its key created now."""
    return Signer(run_keystore().ensure_drone_key(drone_id)[0])


@functools.cache
def ground_signer() -> Signer:
    """Signs as the ground broadcasts (its heartbeat)."""
    return Signer(run_keystore().ensure_ground_key()[0])


def agent_key_config(drone_id: str) -> dict[str, str]:
    """The agent configuration keys naming its key files."""
    keystore = run_keystore()
    keystore.ensure_drone_key(drone_id)
    return {"keyFile": str(keystore.drone_key(drone_id)), "groundKeyFile": str(keystore.ground_pub)}


def agent_key_yaml(drone_id: str) -> str:
    """The same, as lines of a YAML configuration file."""
    return "".join(f"{name}: {value}\n" for name, value in agent_key_config(drone_id).items())
