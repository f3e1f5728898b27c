"""ThreadWatch with real threads: a death by exception or by a silent end is reported once."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator

import pytest

from fleet.bridge.watch import ThreadWatch


@pytest.fixture
def watch() -> Iterator[tuple[ThreadWatch, list[str]]]:
    deaths: list[str] = []
    watch = ThreadWatch(deaths.append)
    watch.install()
    yield watch, deaths
    watch.uninstall()


def _run(
    target: Callable[[], None], name: str, watch: ThreadWatch, gate: threading.Event
) -> threading.Thread:
    def body() -> None:
        gate.wait(10)
        target()

    thread = threading.Thread(target=body, name=name, daemon=True)
    thread.start()
    watch.watch([thread])
    return thread


def test_a_thread_that_raises_is_reported_with_its_traceback(
    watch: tuple[ThreadWatch, list[str]], caplog: pytest.LogCaptureFixture
) -> None:
    w, deaths = watch
    gate = threading.Event()

    def fail() -> None:
        raise ValueError("the writer cannot encode this")

    thread = _run(fail, "redis-writer", w, gate)
    gate.set()
    thread.join(10)
    assert deaths == ["redis-writer"]
    assert w.dead == "redis-writer"
    [record] = [r for r in caplog.records if r.levelno == logging.CRITICAL]
    assert "'redis-writer' died" in record.getMessage()
    assert record.exc_info is not None and record.exc_info[0] is ValueError


def test_a_thread_that_ends_without_an_exception_is_reported_by_check(
    watch: tuple[ThreadWatch, list[str]],
) -> None:
    w, deaths = watch
    gate = threading.Event()
    thread = _run(lambda: None, "ingest", w, gate)
    w.check()
    assert deaths == []  # alive
    gate.set()
    thread.join(10)
    w.check()
    w.check()
    assert deaths == ["ingest"]  # once


def test_threads_ending_after_stopping_are_not_deaths(watch: tuple[ThreadWatch, list[str]]) -> None:
    w, deaths = watch
    gate = threading.Event()
    thread = _run(lambda: None, "monitor", w, gate)
    w.stopping()
    gate.set()
    thread.join(10)
    w.check()
    assert deaths == []


def test_an_unwatched_thread_goes_to_the_previous_hook(watch: tuple[ThreadWatch, list[str]]) -> None:
    w, deaths = watch
    w.uninstall()
    seen: list[str] = []
    previous = threading.excepthook
    threading.excepthook = lambda args: seen.append(getattr(args.thread, "name", ""))
    try:
        w.install()

        def fail() -> None:
            raise RuntimeError("not the bridge's")

        thread = threading.Thread(target=fail, name="someone-else", daemon=True)
        thread.start()
        thread.join(10)
        assert seen == ["someone-else"]
        assert deaths == []
    finally:
        w.uninstall()
        threading.excepthook = previous
