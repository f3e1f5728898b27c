"""The isolation every other test relies on: a private ROS 2 domain per run and free ports."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

from tests.isolation import LOCK_PATTERN, RESERVED_DOMAINS, claim_ros_domain, free_port, free_port_base


def test_two_domain_claims_in_one_process_get_different_ids() -> None:
    first = claim_ros_domain()
    try:
        second = claim_ros_domain(start=first.domain_id)
        try:
            assert second.domain_id != first.domain_id
        finally:
            second.release()
    finally:
        first.release()


def test_the_run_holds_the_lock_of_its_own_domain() -> None:
    run_domain = int(os.environ["ROS_DOMAIN_ID"])
    claim = claim_ros_domain(start=run_domain)
    try:
        assert claim.domain_id != run_domain
    finally:
        claim.release()
    with open(LOCK_PATTERN.format(run_domain)) as lock:
        assert lock.read().strip() == str(os.getpid())


def test_the_run_never_takes_a_domain_reserved_for_manual_experiments() -> None:
    assert int(os.environ["ROS_DOMAIN_ID"]) not in RESERVED_DOMAINS
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100


def test_a_subprocess_sees_the_domain_and_localhost_discovery() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "import os; print(os.environ['ROS_DOMAIN_ID'], os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    ).stdout.split()
    assert out == [os.environ["ROS_DOMAIN_ID"], "LOCALHOST"]


def test_free_port_returns_a_port_bindable_for_tcp_and_udp() -> None:
    port = free_port()
    with (
        socket.socket(socket.AF_INET, socket.SOCK_STREAM) as tcp,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp,
    ):
        tcp.bind(("127.0.0.1", port))
        udp.bind(("127.0.0.1", port))
        assert tcp.getsockname()[1] == udp.getsockname()[1] == port


def test_free_port_base_leaves_every_stepped_port_free() -> None:
    base = free_port_base(3, step=10, kind="tcp")
    socks = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(3)]
    try:
        for i, sock in enumerate(socks):
            sock.bind(("127.0.0.1", base + 10 * i))
    finally:
        for sock in socks:
            sock.close()
