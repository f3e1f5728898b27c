"""Which local ports a simulated fleet uses: the SITL conventions when they are free, free ones if not.

Vehicle ``i`` of the simulator listens on TCP ``tcp_base + 10 i`` (ArduPilot SITL's convention) and
its agent listens on UDP ``udp_base + i`` (PX4 SITL's). A real SITL, a ground station or another
launcher may hold those ports already. A base given on the command line must be free, or the
launch stops with a line naming the option; a base left out is the convention's (14540, 5760) when
every port of it is free, and otherwise the next block above it that is, said in one line.
"""

from __future__ import annotations

from dataclasses import dataclass

from agent.launch.plan import DEFAULT_TCP_BASE, DEFAULT_UDP_BASE, TCP_STEP, LaunchError
from agent.local_ports import Protocol, port_free

#: Where the simulator's vehicles and the agents listen.
HOST = "127.0.0.1"
#: How many blocks above the convention's are tried before giving up.
SEARCH_BLOCKS = 200


@dataclass(frozen=True)
class PortChoice:
    udp_base: int
    tcp_base: int
    #: One line per base that had to move away from the convention's.
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Convention:
    """One kind of port block: vehicle ``i`` uses ``base + step * i``."""

    protocol: Protocol
    option: str
    default: int
    step: int

    def first_taken(self, base: int, count: int) -> int | None:
        """The first port of the block at ``base`` that is not free, or None."""
        ports = range(base, base + self.step * (count - 1) + 1, self.step)
        return next((p for p in ports if not port_free(self.protocol, HOST, p)), None)

    def choose(self, given: int | None, count: int) -> tuple[int, str]:
        """(base, note): ``given`` if free, else the default or the first free block above it."""
        name = self.protocol.upper()
        if given is not None:
            taken = self.first_taken(given, count)
            if taken is not None:
                raise LaunchError(
                    f"{self.option} {given}: {name} {HOST}:{taken} is already in use; "
                    f"choose another {self.option}, or leave it out to pick free ports"
                )
            return given, ""
        taken = self.first_taken(self.default, count)
        if taken is None:
            return self.default, ""
        span = self.step * count
        for block in range(1, SEARCH_BLOCKS + 1):
            base = self.default + block * span
            if base + span > 65536:
                break
            if self.first_taken(base, count) is None:
                return base, (
                    f"{name} {HOST}:{taken} is already in use (a SITL, a ground station or another "
                    f"launcher?): the fleet uses {name} {base} and up instead ({self.option} sets it)"
                )
        raise LaunchError(
            f"no block of {count} free {name} ports above {self.default}; choose one with {self.option}"
        )


UDP = _Convention("udp", "--udp-base", DEFAULT_UDP_BASE, 1)
TCP = _Convention("tcp", "--tcp-base", DEFAULT_TCP_BASE, TCP_STEP)


def choose_ports(count: int, udp_base: int | None = None, tcp_base: int | None = None) -> PortChoice:
    """The bases for ``count`` vehicles; raises :class:`LaunchError` naming the option on a taken port."""
    udp, udp_note = UDP.choose(udp_base, count)
    tcp, tcp_note = TCP.choose(tcp_base, count)
    return PortChoice(udp, tcp, tuple(note for note in (udp_note, tcp_note) if note))
