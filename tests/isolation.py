"""Helpers shared by every test module: free ports and a private ROS 2 domain per test run.

Several test runs share this machine, so nothing here uses a fixed port or domain: ports come from
the OS (or a random probe that checks they are free), and the ROS 2 domain is claimed with a lock
file held for the whole run.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import socket
from dataclasses import dataclass
from typing import IO, Literal

PortKind = Literal["tcp", "udp", "both"]

#: Domain ids a test run may take. 0 is every ROS 2 install's default; 101 is the last id whose
#: ports stay below the Linux ephemeral range with the default participant limit.
DOMAIN_RANGE = range(1, 101)
#: Ids the team uses for manual experiments (see docs/team-brief.md): never taken by a test run.
RESERVED_DOMAINS = frozenset({11, 12, 13, 14})
LOCK_PATTERN = "/tmp/fleetdeck-ros-domain-{}.lock"


def _bindable(port: int, kind: PortKind, host: str = "127.0.0.1") -> bool:
    kinds = ("tcp", "udp") if kind == "both" else (kind,)
    for k in kinds:
        sock_type = socket.SOCK_STREAM if k == "tcp" else socket.SOCK_DGRAM
        with socket.socket(socket.AF_INET, sock_type) as sock:
            try:
                sock.bind((host, port))
            except OSError:
                return False
    return True


def free_port(kind: PortKind = "both", host: str = "127.0.0.1") -> int:
    """A loopback port that is free right now for TCP, UDP or both; the OS picks it."""
    for _ in range(50):
        sock_type = socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM
        with socket.socket(socket.AF_INET, sock_type) as sock:
            sock.bind((host, 0))
            port = sock.getsockname()[1]
        if _bindable(port, kind, host):
            return port
    raise RuntimeError(f"no free {kind} port on {host} after 50 attempts")


def free_port_base(count: int, step: int = 1, kind: PortKind = "both", host: str = "127.0.0.1") -> int:
    """A base port such that ``base + step * i`` is free for every ``i < count``: what the
    simulator's ``--udp-base``/``--tcp-base`` need. Probed below the Linux ephemeral range so the OS
    does not hand these ports to an outgoing connection meanwhile."""
    span = step * (count - 1) + 1
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20_000, 32_000 - span)
        if all(_bindable(base + step * i, kind, host) for i in range(count)):
            return base
    raise RuntimeError(f"no block of {count} free {kind} ports (step {step}) on {host}")


@dataclass
class DomainClaim:
    """A ROS 2 domain id held by this process until :meth:`release` (or process exit)."""

    domain_id: int
    lock_path: str
    _handle: IO[str]

    def release(self) -> None:
        with contextlib.suppress(OSError):
            fcntl.flock(self._handle, fcntl.LOCK_UN)
        self._handle.close()


def claim_ros_domain(start: int | None = None) -> DomainClaim:
    """Claim a free ROS 2 domain id: try each id from a random start, taking the first whose lock
    file we can ``flock`` exclusively. ``flock`` locks belong to the open file, so two claims in one
    process also get different ids, and the kernel drops the lock if the process dies."""
    ids = [d for d in DOMAIN_RANGE if d not in RESERVED_DOMAINS]
    first = random.randrange(len(ids)) if start is None else ids.index(start)
    for domain_id in ids[first:] + ids[:first]:
        path = LOCK_PATTERN.format(domain_id)
        handle = open(path, "a+")  # noqa: SIM115 -- kept open while the claim lives
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        return DomainClaim(domain_id, path, handle)
    raise RuntimeError(f"every ROS 2 domain id in {DOMAIN_RANGE} is taken by another test run")
