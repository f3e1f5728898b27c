"""The agent obeys only the ground (agent/auth.py): a publisher on the real ROS 2 topics without
the drone's key cannot arm it, cannot replay what the ground signed, and cannot keep it from its
link-loss action with fake heartbeats or garbage on the command topic. Real simulator, real agent."""

from __future__ import annotations

import json
import re
import secrets
import signal
import time
from typing import Any

from agent.protocol.keystore import new_ed25519_key
from agent.protocol.signing import HmacKey, Signer
from tests.ros_probe import wait_until
from tests.support.fleet import COMMANDS, HEARTBEAT, flying_stack
from tests.support.keys import drone_signer

DRONE = "drone01"


def _command(cmd: str, cmd_id: str, **params: object) -> str:
    return json.dumps({"droneId": DRONE, "timestamp": int(time.time() * 1000), "cmdId": cmd_id,
                       "mode": "action", "cmd": cmd, **params})  # fmt: skip


def _counters_at_stop(agent) -> dict[str, int]:
    """The counters the agent logs as it stops."""
    agent.stop(signal.SIGINT)
    match = re.search(r"Counters: (\{.*\})", agent.output())
    assert match, agent.output()[-3000:]
    return json.loads(match.group(1))


def test_an_unsigned_or_forged_arm_is_refused_and_a_replayed_one_too(tmp_path):
    with flying_stack(tmp_path, "px4", drone_id=DRONE) as (sim, agent, probe):
        probe.publish(COMMANDS, _command("arm", "unsigned-arm"))
        forged = Signer(HmacKey(f"{DRONE}@1", DRONE, secrets.token_bytes(32)))
        probe.publish(COMMANDS, forged.seal("command", _command("arm", "forged-arm")))
        # Signed, for the ground's key of another drone: not this drone's to obey.
        probe.send("drone99", "arm")
        # The ground's own arm, recorded on the way; then the ground disarms.
        cmd_id = "real-arm"
        recorded = drone_signer(DRONE).seal("command", _command("arm", cmd_id))
        probe.publish(COMMANDS, recorded)
        probe.wait_state(cmd_id, "success", 15)
        disarm = probe.send(DRONE, "disarm")
        probe.wait_state(disarm, "success", 15)
        wait_until(lambda: sim.truth()["armed"] is False, 10, "the drone disarmed")
        probe.publish(COMMANDS, recorded)  # played back by whoever recorded it
        later = probe.send(DRONE, "land")  # a signed command after: the replay was handled before it
        probe.answer(later, 15)
        assert sim.truth()["armed"] is False
        assert probe.statuses_of("unsigned-arm") == probe.statuses_of("forged-arm") == []
        assert [s["state"] for s in probe.statuses_of(cmd_id)] == ["success"]  # once, not twice
        counters = _counters_at_stop(agent)
    assert counters["unsigned_command"] == 1
    assert counters["bad_signature_command"] == 1
    assert counters["replayed_command"] == 1
    assert counters["other_drone"] >= 1
    assert "Refused a command: unsigned" in agent.output()


def test_fake_heartbeats_and_garbage_do_not_hold_off_the_link_loss_action(tmp_path):
    settings: dict[str, Any] = {"linkLossTimeoutS": 2, "linkLossAction": "land"}
    with flying_stack(tmp_path, "px4", drone_id=DRONE, **settings) as (sim, agent, probe):
        probe.heartbeat()
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        takeoff = probe.send(DRONE, "takeoff", alt=3)
        probe.wait_state(takeoff, "finish", 60)
        # The ground falls silent; an attacker keeps "the ground" talking every 200 ms.
        impostor = Signer(new_ed25519_key("ground"))  # named as the ground's key, but not it
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any(s.get("state") == "link_loss" for s in probe.statuses):
            beat = json.dumps({"source": "ground", "timestamp": int(time.time() * 1000)})
            probe.publish(HEARTBEAT, beat)
            probe.publish(HEARTBEAT, impostor.seal("heartbeat", beat))
            probe.publish(COMMANDS, "garbage")
            probe.publish(COMMANDS, _command("cancel", "unsigned-cancel"))
            time.sleep(0.2)
        status = next((s for s in probe.statuses if s.get("state") == "link_loss"), None)
        assert status is not None, "no link_loss: the fakes held it off"
        assert status["action"] == "land"
        wait_until(lambda: "land" in sim.truth()["mode"].lower(), 10, "the land mode")
        counters = _counters_at_stop(agent)
    assert counters["unsigned_heartbeat"] >= 5
    assert counters["bad_signature_heartbeat"] >= 5  # the ground's key id, not its key
    assert counters["unsigned_command"] >= 10
