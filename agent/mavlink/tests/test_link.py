"""The link's own protocol duties against a scripted MAVLink peer on real loopback UDP.

The peer is not a simulator: it sends exactly the bytes a test needs (an ACK only on the second
try, a clock that jumps back), which the simulator cannot be told to do.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from agent.mavlink.connection import parse_url
from agent.mavlink.driver import CommandRejected
from agent.mavlink.link import MavLink
from agent.mavlink.tests.mavbytes import autopilot_encoder, mavlink


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ScriptedPeer:
    """An "autopilot" that heartbeats to the agent's UDP port and records what it receives."""

    def __init__(self, agent_port: int, autopilot: int = mavlink.MAV_AUTOPILOT_PX4):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.agent = ("127.0.0.1", agent_port)
        self.enc = autopilot_encoder()
        self.parser = mavlink.MAVLink(None)
        self.autopilot = autopilot
        self.beating = True
        self.received: list[Any] = []
        self.on_message = lambda msg: None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.enc), self.agent)

    def _run(self) -> None:
        next_beat = 0.0
        while not self._stop.is_set():
            if self.beating and time.monotonic() >= next_beat:
                self.send(
                    self.enc.heartbeat_encode(
                        mavlink.MAV_TYPE_QUADROTOR, self.autopilot, 1, 0x03040000, mavlink.MAV_STATE_STANDBY
                    )
                )
                next_beat = time.monotonic() + 0.1
            try:
                data = self.sock.recv(2048)
            except TimeoutError:
                continue
            for msg in self.parser.parse_buffer(data) or []:
                self.received.append(msg)
                self.on_message(msg)

    def __enter__(self) -> ScriptedPeer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


@pytest.fixture
def link_and_peer() -> Iterator[tuple[MavLink, ScriptedPeer]]:
    port = free_udp_port()
    link = MavLink(parse_url(f"udp://127.0.0.1:{port}"), heartbeat_timeout_s=0.5, ack_timeout_s=0.9)
    link.start()
    with ScriptedPeer(port) as peer:
        assert link.identified.wait(3.0)
        yield link, peer
    link.close()


def wait_until(predicate: Any, timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def test_it_identifies_the_autopilot_and_heartbeats_as_a_companion_computer(link_and_peer) -> None:
    link, peer = link_and_peer
    assert link.autopilot == "px4"
    assert (link.target_system, link.target_component) == (1, 1)
    assert wait_until(lambda: any(m.get_type() == "HEARTBEAT" for m in peer.received), 2.5)
    ours = next(m for m in peer.received if m.get_type() == "HEARTBEAT")
    assert (ours.get_srcSystem(), ours.get_srcComponent()) == (245, 191)
    assert ours.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert ours.autopilot == mavlink.MAV_AUTOPILOT_INVALID


def test_it_retries_a_command_with_a_rising_confirmation_until_acknowledged(link_and_peer) -> None:
    link, peer = link_and_peer

    def ack_second_try(msg: Any) -> None:
        if msg.get_type() == "COMMAND_LONG" and msg.confirmation == 1:
            peer.send(peer.enc.command_ack_encode(msg.command, mavlink.MAV_RESULT_DENIED, 0, 0, 245, 191))

    peer.on_message = ack_second_try
    result = link.command("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
    assert result == mavlink.MAV_RESULT_DENIED
    tries = [m.confirmation for m in peer.received if m.get_type() == "COMMAND_LONG"]
    assert tries == [0, 1]


def test_it_gives_up_naming_the_timeout_when_nothing_acknowledges(link_and_peer) -> None:
    link, peer = link_and_peer
    with pytest.raises(CommandRejected) as error:
        link.command_ok("land", mavlink.MAV_CMD_NAV_LAND)
    assert error.value.reason == "no acknowledgement within 0.9 s"
    assert sum(m.get_type() == "COMMAND_LONG" for m in peer.received) == 3


def test_a_refusal_names_the_mav_result(link_and_peer) -> None:
    link, peer = link_and_peer
    peer.on_message = lambda m: (
        m.get_type() == "COMMAND_LONG"
        and peer.send(
            peer.enc.command_ack_encode(m.command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, 0, 0, 245, 191)
        )
    )
    with pytest.raises(CommandRejected) as error:
        link.command_ok("takeoff", mavlink.MAV_CMD_NAV_TAKEOFF)
    assert error.value.reason == "denied by autopilot (MAV_RESULT_TEMPORARILY_REJECTED)"


def test_it_confirms_a_parameter_through_its_echo(link_and_peer) -> None:
    link, peer = link_and_peer
    peer.on_message = lambda m: (
        m.get_type() == "PARAM_SET"
        and peer.send(peer.enc.param_value_encode(m.param_id.encode(), m.param_value, m.param_type, 1, 0))
    )
    link.set_param("return", "RTL_RETURN_ALT", 25.0, mavlink.MAV_PARAM_TYPE_REAL32)
    sets = [m for m in peer.received if m.get_type() == "PARAM_SET"]
    assert [(m.param_id, m.param_value) for m in sets] == [("RTL_RETURN_ALT", 25.0)]


def test_connected_drops_without_heartbeats_and_returns_with_them(link_and_peer) -> None:
    link, peer = link_and_peer
    reasons: list[str] = []
    link.on_link_up = reasons.append
    assert wait_until(lambda: link.state().connected)
    peer.beating = False
    assert wait_until(lambda: not link.state().connected, 2.0)
    peer.beating = True
    assert wait_until(lambda: link.state().connected, 2.0)
    assert wait_until(lambda: "reconnect" in reasons, 1.0)


def test_a_boot_clock_going_backwards_is_a_reboot(link_and_peer) -> None:
    link, peer = link_and_peer
    reasons: list[str] = []
    link.on_link_up = reasons.append
    peer.send(peer.enc.home_position_encode(1, 1, 8000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
    peer.send(peer.enc.attitude_encode(60_000, 0, 0, 0, 0, 0, 0))
    assert wait_until(lambda: link.state().home is not None)
    peer.send(peer.enc.attitude_encode(300, 0, 0, 0, 0, 0, 0))
    assert wait_until(lambda: "reboot" in reasons)
    assert link.state().home is None


def test_listeners_get_snapshots_and_status_texts_off_the_reader_thread(link_and_peer) -> None:
    link, peer = link_and_peer
    texts: list[tuple[int, str]] = []
    threads: set[str] = set()
    link.add_listener(
        lambda s: threads.add(threading.current_thread().name), lambda sev, t: texts.append((sev, t))
    )
    peer.send(peer.enc.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL, b"PreArm: GPS not healthy"))
    assert wait_until(lambda: texts == [(mavlink.MAV_SEVERITY_CRITICAL, "PreArm: GPS not healthy")])
    assert link.texts_since(("PreArm:",), 0.0) == ["PreArm: GPS not healthy"]
    assert threads and all(name.startswith("mavlink-dispatch") for name in threads)


def test_other_systems_are_ignored(link_and_peer) -> None:
    link, peer = link_and_peer
    stranger = autopilot_encoder(system_id=7)
    msg = stranger.global_position_int_encode(0, 10_000_000, 10_000_000, 0, 0, 0, 0, 0, 0)
    peer.sock.sendto(msg.pack(stranger), peer.agent)
    time.sleep(0.3)
    assert link.state().position is None
