"""fleet.runtime: the garbage-collector tuning of the long-running ground processes."""

from __future__ import annotations

import gc

import pytest

from fleet import runtime


@pytest.fixture
def fresh_process_state(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(runtime, "_frozen", False)
    yield
    gc.unfreeze()


def test_it_moves_what_exists_at_start_up_out_of_the_collectors_sight(fresh_process_state: None) -> None:
    gc.unfreeze()
    runtime.calm_gc()
    assert gc.get_freeze_count() > 0
    assert gc.isenabled()  # garbage created afterwards is still collected


def test_it_freezes_only_once_per_process(fresh_process_state: None) -> None:
    runtime.calm_gc()
    gc.unfreeze()
    runtime.calm_gc()
    assert gc.get_freeze_count() == 0
