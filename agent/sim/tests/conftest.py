"""Run the real simulator in-process on free ports and talk to it with a plain pymavlink client."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import replace

import pytest
from pymavlink import mavutil

from agent.mavlink import libevents
from agent.sim.config import SimConfig, VehicleConfig, default_fleet
from agent.sim.control import request
from agent.sim.server import Simulator

mavutil.set_dialect("ardupilotmega")
M = mavutil.mavlink
libevents.register(M)
SPEEDUP = 10.0
#: Boot readiness delay of the test vehicles (sim seconds): far shorter than the firmware's, so the
#: suite stays quick; tests of the delay itself set their own.
READY_S = 3.0


class Client:
    """A companion-computer stand-in: real sockets, real MAVLink, no knowledge of the simulator."""

    def __init__(self, conn, sim: Simulator, index: int = 0):
        self.conn = conn
        self.sim = sim
        self.index = index
        self.sysid = index + 1
        #: Every STATUSTEXT and EVENT seen, so those sent before an ACK are not lost meanwhile.
        self.texts: list[str] = []
        self.events: list = []

    # --- MAVLink ------------------------------------------------------------------------------
    def wait(self, mtype: str | list[str], cond: Callable | None = None, timeout: float = 3.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            mt = msg.get_type()
            self._keep(msg)
            if (mt == mtype or (isinstance(mtype, list) and mt in mtype)) and (cond is None or cond(msg)):
                return msg
        return None

    def drain(self) -> None:
        """Read everything pending (keeping STATUSTEXTs) so later waits see fresh messages."""
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            self._keep(msg)

    def _keep(self, msg) -> None:
        if msg.get_type() == "STATUSTEXT":
            self.texts.append(msg.text)
        elif msg.get_type() == "EVENT":
            self.events.append(msg)

    def event_ids(self) -> list[int]:
        """Ids of the EVENTs seen so far (after reading what is pending)."""
        self.drain()
        return [e.id for e in self.events]

    def text(self, fragment: str, timeout: float = 3.0) -> str | None:
        """The first STATUSTEXT containing ``fragment`` (case-insensitive), seen or still to come."""
        frag = fragment.lower()
        self.drain()
        for t in self.texts:
            if frag in t.lower():
                return t
        msg = self.wait("STATUSTEXT", lambda m: frag in m.text.lower(), timeout)
        return None if msg is None else msg.text

    def long(self, command: int, *params: float, timeout: float = 3.0):
        p = [*params, *[0.0] * (7 - len(params))]
        self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)
        return self.ack(command, timeout)

    def int_(  # noqa: PLR0917 - COMMAND_INT's own field order
        self, command: int, frame: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0, timeout=3.0
    ):
        self.conn.mav.command_int_send(self.sysid, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)
        return self.ack(command, timeout)

    def request(self, msg_id: int, *params: float, timeout: float = 3.0) -> tuple[int | None, object]:
        """REQUEST_MESSAGE: (the ACK's result, the message or None), in whichever order they come
        (PX4 sends the message first, ArduPilot the ACK)."""
        self.conn.mav.command_long_send(
            self.sysid, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, *params, *[0.0] * (6 - len(params))
        )
        result, found = None, None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and (result is None or (found is None and result == 0)):
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            self._keep(msg)
            if msg.get_type() == "COMMAND_ACK" and msg.command == M.MAV_CMD_REQUEST_MESSAGE:
                result = msg.result
            elif msg.get_msgId() == msg_id:
                found = msg
        return result, found

    def ack(self, command: int, timeout: float = 3.0) -> int | None:
        msg = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout)
        return None if msg is None else msg.result

    def heartbeat(self, timeout: float = 3.0):
        self.drain()
        return self.wait("HEARTBEAT", lambda m: m.get_srcSystem() == self.sysid, timeout)

    def set_interval(self, msg_id: int, hz: float) -> int | None:
        return self.long(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz if hz > 0 else -1)

    # --- ground truth -------------------------------------------------------------------------
    def control(self, **req) -> dict:
        assert self.sim.control is not None, "the simulator was started without a control port"
        return request(self.sim.control.port, {"vehicle": self.index, **req})

    def state(self) -> dict:
        return self.control(query="state")

    def until(self, pred: Callable[[dict], bool], timeout: float = 5.0) -> dict:
        """Poll the true state until ``pred`` holds; fails the test on timeout."""
        deadline = time.monotonic() + timeout
        st = self.state()
        while not pred(st):
            if time.monotonic() > deadline:
                pytest.fail(f"condition not reached; last state {st}")
            time.sleep(0.02)
            self.drain()
            st = self.state()
        return st

    def wait_ready(self, timeout: float = 3.0) -> None:
        """Past the boot-time estimator convergence (READY_S)."""
        self.until(lambda s: s["sim_time_s"] > READY_S + 0.5, timeout)

    def close(self) -> None:
        self.conn.close()


def distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    dn = math.radians(lat2 - lat1) * 6378137.0
    de = math.radians(lon2 - lon1) * 6378137.0 * math.cos(math.radians(lat1))
    return math.hypot(dn, de)


@pytest.fixture
def make_sim() -> Iterator[Callable[..., tuple[Simulator, Client]]]:
    """``make_sim(autopilot=..., transport="udp"|"tcp", **SimConfig overrides)`` -> (sim, client)."""
    made: list[tuple[Simulator, Client]] = []

    def factory(
        autopilot: str = "px4",
        transport: str = "udp",
        vehicles: tuple[VehicleConfig, ...] | None = None,
        speedup: float = SPEEDUP,
        **overrides,
    ):
        vehicles = vehicles or default_fleet(1, autopilot, ready_after_s=READY_S)
        listen = None
        udp_base = 14540
        if transport == "udp":
            listen = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
            udp_base = listen.port.getsockname()[1]
        else:
            # Nobody listens on the UDP side: aim it at a port we own and never read.
            listen_sink = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
            udp_base = listen_sink.port.getsockname()[1]
        cfg = replace(
            SimConfig(), vehicles=vehicles, speedup=speedup, udp_base=udp_base, tcp_base=0, **overrides
        )
        sim = Simulator(cfg)
        sim.start()
        if transport == "tcp":
            listen_sink.close()
            tcp = sim.vehicles[0].tcp
            assert tcp is not None
            conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp.port}", source_system=255)
        else:
            conn = listen
        client = Client(conn, sim)
        made.append((sim, client))
        return sim, client

    yield factory
    for sim, client in made:
        client.close()
        sim.stop()


class SteppedSim:
    """The simulator stepped by hand in sim time, its vehicle 0 driven over real UDP: timings are
    measured in simulated seconds, independent of the machine's load."""

    def __init__(self, autopilot: str, ready_after_s: float = READY_S, **vehicle):
        self.listen = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
        port = self.listen.port.getsockname()[1]
        cfg_vehicle = replace(default_fleet(1, autopilot, ready_after_s=ready_after_s)[0], **vehicle)
        self.cfg = replace(SimConfig(), vehicles=(cfg_vehicle,), udp_base=port, tcp_base=0)
        self.sim = Simulator(self.cfg)
        self.sim.open()
        self.v = self.sim.vehicles[0].vehicle
        self.p = self.sim.vehicles[0].personality
        #: Every message received, in order.
        self.received: list = []
        # The client learns where to send from the vehicle's first messages.
        self.run(1.1, lambda: bool(self.received))

    @property
    def now(self) -> float:
        return self.sim.now

    def run(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Step ``seconds`` of sim time, or until ``until()`` holds (True if it did)."""
        for _ in range(round(seconds / self.cfg.step_s)):
            self.sim.step(self.cfg.step_s)
            self.sim.service(0.0)
            self.pump()
            if until is not None and until():
                return True
        return until is None

    def pump(self) -> None:
        while (msg := self.listen.recv_match(blocking=False)) is not None:
            self.received.append(msg)

    def send(self, build: Callable) -> None:
        """``build(mav)`` sends one message; it is handled before the next step."""
        build(self.listen.mav)
        self.sim.service(0.5)  # waits for the datagram (loopback: at once)
        self.pump()

    def long(self, command: int, *p: float) -> int | None:
        start = len(self.received)
        self.send(lambda mav: mav.command_long_send(1, 1, command, 0, *p, *[0.0] * (7 - len(p))))
        self.run(0.2, lambda: self.ack_of(command, start) is not None)
        return self.ack_of(command, start)

    def ack_of(self, command: int, since: int = 0) -> int | None:
        for msg in self.received[since:]:
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg.result
        return None

    def of_type(self, mtype: str, since: int = 0) -> list:
        return [m for m in self.received[since:] if m.get_type() == mtype]

    def texts(self, since: int = 0) -> list[str]:
        return [m.text for m in self.of_type("STATUSTEXT", since)]

    def close(self) -> None:
        self.listen.close()
        self.sim.close()


@pytest.fixture
def stepped() -> Iterator[Callable[..., SteppedSim]]:
    made: list[SteppedSim] = []

    def factory(autopilot: str, **kw) -> SteppedSim:
        s = SteppedSim(autopilot, **kw)
        made.append(s)
        return s

    yield factory
    for s in made:
        s.close()
