"""The write flow's states, and what happens under a server that is not daphne."""

from __future__ import annotations

import asyncio
import functools

from fleet.live.flow import WriteFlow, attach


def test_a_paused_flow_holds_the_sender_until_resumed_or_stopped() -> None:
    async def scenario() -> list[str]:
        flow, order = WriteFlow(), []

        async def sender() -> None:
            await flow.writable()
            order.append("sent")

        await flow.writable()  # writable from the start
        flow.pauseProducing()
        task = asyncio.create_task(sender())
        await asyncio.sleep(0.05)
        order.append("still paused")
        flow.resumeProducing()
        await task
        flow.pauseProducing()
        task = asyncio.create_task(sender())
        await asyncio.sleep(0.01)
        flow.stopProducing()  # the connection is gone: nothing may stay blocked on it
        await asyncio.wait_for(task, 1)
        assert flow.pauses == 2
        return order

    assert asyncio.run(scenario()) == ["still paused", "sent", "sent"]


def test_a_server_without_a_daphne_transport_gets_no_flow() -> None:
    async def send(message: dict) -> None:
        return None

    assert attach(send) is None
    assert attach(functools.partial(send)) is None
    assert attach(functools.partial(lambda protocol, message: None, object())) is None


def test_a_transport_that_refuses_a_producer_leaves_the_socket_without_flow(caplog) -> None:
    class Transport:  # one with a producer of its own it will not give up
        producer = None

        def registerProducer(self, producer: object, streaming: bool) -> None:
            raise RuntimeError("Cannot register producer: one was never unregistered")

    class Protocol:
        transport = Transport()

    assert attach(functools.partial(lambda protocol, message: None, Protocol())) is None
    assert "no back-pressure" in caplog.text
