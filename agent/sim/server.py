"""The simulator process: one single-threaded loop over every vehicle and socket.

Physics advances in fixed steps of simulated time (``step_s``); sim time runs at wall time times
``speedup``. Between steps the loop waits in the selector for MAVLink and control traffic, so a
command takes effect at the next step boundary: the same commands at the same sim times give the
same path whatever the speed-up (the basis of the determinism and speed-up tests).
"""

from __future__ import annotations

import math
import selectors
import threading
import time
from typing import Any

from agent.sim import personalities
from agent.sim.config import ConfigError, FaultSpec, SimConfig, parse_fault
from agent.sim.control import ControlServer
from agent.sim.faults import FaultError, FaultState
from agent.sim.transport import TcpServer, UdpLink
from agent.sim.vehicle import Vehicle

#: At most this many physics steps before the loop services sockets again.
MAX_STEPS_PER_TURN = 50
LANDED_NAMES = {0: "undefined", 1: "on_ground", 2: "in_air", 3: "takeoff", 4: "landing"}


class SimVehicle:
    """A vehicle with its personality, faults and links."""

    def __init__(self, sim: Simulator, index: int):
        cfg = sim.cfg.vehicles[index]
        self.index = index
        # One link per vehicle, so sysids may repeat past 254 vehicles.
        self.vehicle = Vehicle(index, cfg, cfg.sysid or index % 254 + 1, sim.cfg.seed)
        self.personality = personalities.create(self.vehicle)
        self.faults = FaultState(self.vehicle, cfg.faults, self._link_reset)
        self.vehicle.request_reboot = lambda: self.faults.apply(FaultSpec("reboot", params={"force": True}))
        self.udp: UdpLink | None = None
        self.tcp: TcpServer | None = None
        self.udp_port = sim.cfg.udp_base + index

    def open(self, sim: Simulator) -> None:
        cfg = sim.cfg
        handle = self._on_message
        self.udp = UdpLink(sim.sel, cfg.bind, (cfg.udp_host, self.udp_port), handle)
        tcp_port = cfg.tcp_base + 10 * self.index if cfg.tcp_base else 0
        self.tcp = TcpServer(sim.sel, cfg.bind, tcp_port, handle)
        udp, tcp = self.udp, self.tcp

        def fanout(buf: bytes) -> None:
            udp.send(buf)
            if tcp.clients:
                tcp.send(buf)

        self.vehicle.writer.sink = fanout

    def close(self) -> None:
        if self.udp:
            self.udp.close()
        if self.tcp:
            self.tcp.close()

    def _on_message(self, msg) -> None:
        if self.vehicle.link_up:
            self.personality.handle(msg)

    def _link_reset(self) -> None:
        if self.tcp:
            self.tcp.drop_clients()

    def step(self, dt: float) -> None:
        v = self.vehicle
        v.step(dt)
        self.personality.tick()
        self.faults.tick()
        if v.link_down_until < v.now:
            self.personality.send_stream(v.now)

    def state(self) -> dict[str, Any]:
        v = self.vehicle
        lat, lon = v.position()
        hlat, hlon = v.home_position()
        k = v.kin
        return {
            "vehicle": self.index,
            "autopilot": v.cfg.autopilot,
            "sysid": v.sysid,
            "lat": lat,
            "lon": lon,
            "alt_amsl": v.alt_amsl,
            "relative_alt": v.relative_alt,
            "armed": v.armed,
            "mode": self.personality.mode_name(),
            "landed": v.landed,
            "landed_state": LANDED_NAMES.get(v.landed_state(), "undefined"),
            "battery": v.battery.fraction,
            "voltage_v": v.battery.voltage_v,
            "heading": v.heading_deg(),
            "yaw_turned_deg": math.degrees(k.yaw_turned),
            "speed": k.speed(),
            "ground_speed": k.ground_speed(),
            "velocity_ned": [k.vn, k.ve, k.vd],
            "home": {"lat": hlat, "lon": hlon, "alt_amsl": v.home_alt},
            "origin": {"lat": v.frame.lat0, "lon": v.frame.lon0, "alt_amsl": v.frame.alt0},
            "gps_fix": 3 if v.gps_ok else 1,
            "satellites": v.satellites if v.gps_ok else 0,
            "link_up": v.link_up,
            "rc_active": v.rc_active,
            "failed_checks": v.failed_checks(),
            "wind": {"speed_mps": v.wind_speed, "direction_deg": v.wind_direction},
            "task": v.task,
            "hold_since": v.hold_since,
            "distance_m": k.distance_m,
            "sim_time_s": v.now,
            "time_boot_ms": v.time_boot_ms,
            "udp_port": self.udp_port,
            "udp_local_port": self.udp.local_port if self.udp else None,
            "tcp_port": self.tcp.port if self.tcp else None,
        }


class Simulator:
    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        self.sel = selectors.DefaultSelector()
        self.now = 0.0
        self.vehicles = [SimVehicle(self, i) for i in range(len(cfg.vehicles))]
        self.control: ControlServer | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.steps = 0
        #: Worst observed lag of sim time behind its wall-clock target (sim seconds).
        self.max_lag_s = 0.0
        self.lag_s = 0.0
        self._opened = False

    # --- life cycle ---------------------------------------------------------------------------
    def open(self) -> None:
        """Bind every socket; raises OSError naming the port on failure."""
        try:
            for sv in self.vehicles:
                sv.open(self)
            self.control = ControlServer(self.sel, self.cfg.bind, self.cfg.control_port, self.respond)
        except OSError:
            self.close()
            raise
        self._opened = True

    def close(self) -> None:
        for sv in self.vehicles:
            sv.close()
        if self.control:
            self.control.close()
            self.control = None
        self.sel.close()
        self._opened = False

    def run(self) -> None:
        """Run until :meth:`stop`; sim time follows wall time times the speed-up."""
        if not self._opened:
            self.open()
        dt = self.cfg.step_s
        speedup = self.cfg.speedup
        t0 = time.perf_counter() - self.now / speedup
        while not self._stop.is_set():
            target = (time.perf_counter() - t0) * speedup
            n = 0
            while self.now + dt <= target and n < MAX_STEPS_PER_TURN:
                self.step(dt)
                n += 1
            self.lag_s = max(0.0, target - self.now - dt)
            if self.now > 1.0:
                self.max_lag_s = max(self.max_lag_s, self.lag_s)
            wait = (self.now + dt - target) / speedup
            self.service(min(max(wait, 0.0), 0.05))

    def service(self, timeout: float = 0.0) -> None:
        """Handle pending socket events (used by :meth:`run`, and by tests that step by hand)."""
        for key, mask in self.sel.select(timeout):
            key.data(mask)

    def step(self, dt: float) -> None:
        self.now += dt
        self.steps += 1
        for sv in self.vehicles:
            sv.step(dt)

    def start(self) -> threading.Thread:
        """Open and run in a background thread (tests, benchmarks)."""
        self.open()
        self._thread = threading.Thread(target=self._run_and_close, name="agent.sim", daemon=True)
        self._thread.start()
        return self._thread

    def _run_and_close(self) -> None:
        try:
            self.run()
        finally:
            self.close()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    # --- control socket -----------------------------------------------------------------------
    def respond(self, req: dict[str, Any]) -> dict[str, Any]:
        query = req.get("query")
        if query == "vehicles":
            return {"ok": True, "vehicles": [self._describe(sv) for sv in self.vehicles]}
        if query == "time":
            return {"ok": True, "sim_time_s": self.now, "speedup": self.cfg.speedup, "lag_s": self.lag_s}
        idx = req.get("vehicle")
        if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < len(self.vehicles):
            return {
                "ok": False,
                "error": f"vehicle: must be an index in [0, {len(self.vehicles) - 1}], got {idx!r}",
            }
        sv = self.vehicles[idx]
        if query == "state":
            return {"ok": True, **sv.state()}
        if query is not None:
            return {"ok": False, "error": f"query: unknown query {query!r} (state, vehicles, time)"}
        if "fault" not in req:
            return {"ok": False, "error": "request needs 'fault' or 'query'"}
        try:
            spec = parse_fault(req, "fault", need_at=False)
            sv.faults.apply(spec)
        except (ConfigError, FaultError) as exc:
            return {"ok": False, "error": str(exc)}
        return {"ok": True}

    def _describe(self, sv: SimVehicle) -> dict[str, Any]:
        v = sv.vehicle
        return {
            "vehicle": sv.index,
            "autopilot": v.cfg.autopilot,
            "sysid": v.sysid,
            "udp_port": sv.udp_port,
            "tcp_port": sv.tcp.port if sv.tcp else None,
            "lat": v.cfg.lat,
            "lon": v.cfg.lon,
            "alt": v.cfg.alt,
        }

    def describe_lines(self) -> list[str]:
        """One line per vehicle, as printed at start-up."""
        out = []
        for sv in self.vehicles:
            d = self._describe(sv)
            out.append(
                f"vehicle {d['vehicle']} autopilot={d['autopilot']} sysid={d['sysid']} "
                f"udp={self.cfg.udp_host}:{d['udp_port']} tcp={self.cfg.bind}:{d['tcp_port']} "
                f"lat={d['lat']:.7f} lon={d['lon']:.7f} alt={d['alt']:.2f}"
            )
        return out
