"""The per-client coalescing rules, with a clock the tests move by hand."""

from __future__ import annotations

import json

import pytest

from fleet.domain.events import CommandSource, DroneForgotten, SourceKind, event_to_dict
from fleet.live.coalesce import (
    BURST,
    MAX_EVENTS_PER_FRAME,
    MAX_FRAME_CHARS,
    ClientStream,
    LiveLimits,
    drone_entry,
    events_frame,
    forgotten_drone,
    snapshot_frames,
    telemetry_frame,
)


def telem(drone_id: str, seq: int) -> str:
    return json.dumps({"droneId": drone_id, "timestamp": seq, "seq": seq})


def drain(stream: ClientStream) -> list[dict]:
    frames = []
    while (text := stream.pop_frame()) is not None:
        frames.append(json.loads(text))
    return frames


def synced(limits: LiveLimits) -> ClientStream:
    """A client's stream once its first snapshot is out (its telemetry waits for that)."""
    stream = ClientStream(limits, now=0.0)
    stream.offer_snapshot(snapshot_frames([]))
    assert drain(stream) == [{"type": "snapshot", "part": 1, "parts": 1, "drones": {}}]
    return stream


def run(stream: ClientStream, until: float, step: float, publish: dict[str, float], start: float = 0.0):
    """Publish each drone at its rate from ``start`` to ``until``, flushing whenever due; return the
    frames in send order (the client keeps up)."""
    frames: list[dict] = []
    next_pub = dict.fromkeys(publish, start)
    seq = 0
    now = start
    while now < until:
        for drone_id, period in publish.items():
            while next_pub[drone_id] <= now:
                seq += 1
                stream.offer_telemetry(drone_id, telem(drone_id, seq))
                next_pub[drone_id] += period
        due = stream.next_flush_at()
        if due is not None and due <= now:
            stream.flush(now)
        frames.extend(drain(stream))
        now += step
    return frames


def test_frames_are_valid_json_built_from_raw_messages() -> None:
    entries = [drone_entry("drone01", telem("drone01", 1)), drone_entry('we"ird', telem('we"ird', 2))]
    frame = json.loads(telemetry_frame(entries))
    assert frame == {
        "type": "telemetry",
        "drones": {
            "drone01": {"droneId": "drone01", "timestamp": 1, "seq": 1},
            'we"ird': {"droneId": 'we"ird', "timestamp": 2, "seq": 2},
        },
    }
    assert json.loads(events_frame(['{"event":"StateChanged"}', '{"event":"LogLine"}'])) == {
        "type": "events",
        "events": [{"event": "StateChanged"}, {"event": "LogLine"}],
    }


def test_it_keeps_only_the_latest_telemetry_of_each_drone_between_flushes() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.02))
    for seq in range(1, 6):
        stream.offer_telemetry("drone01", telem("drone01", seq))
    stream.offer_telemetry("drone02", telem("drone02", 9))
    assert stream.flush(1.0)
    frames = drain(stream)
    assert len(frames) == 1
    assert frames[0]["drones"]["drone01"]["seq"] == 5
    assert frames[0]["drones"]["drone02"]["seq"] == 9
    assert stream.coalesced_total == 4
    assert stream.dropped_total == 0


def test_a_drone_faster_than_the_limit_is_sent_at_the_limit() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.02))
    frames = run(stream, until=10.0, step=0.005, publish={"fast": 0.02})  # 50 Hz in
    sent = sum(1 for f in frames if "fast" in f["drones"])
    assert 5 * 10 <= sent <= 5 * 10 + BURST
    assert stream.coalesced_total > 400


def test_a_drone_at_the_limit_is_never_held_back() -> None:
    """5 Hz in, 5 Hz allowed: every message goes out, in the first flush after it arrives."""
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.02))
    frames = run(stream, until=10.0, step=0.01, publish={"d1": 0.2, "d2": 0.2})
    assert sum(1 for f in frames if "d1" in f["drones"]) == 50
    assert stream.coalesced_total == 0


def test_batches_are_at_least_the_minimum_gap_apart() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.1))
    stream.offer_telemetry("d1", telem("d1", 1))
    assert stream.flush(0.0)
    stream.offer_telemetry("d2", telem("d2", 2))
    assert not stream.flush(0.05)
    assert stream.next_flush_at() == pytest.approx(0.1)
    assert stream.flush(0.1)


def test_a_rate_limited_drone_is_flushed_when_its_token_is_back() -> None:
    stream = synced(LiveLimits(max_rate_hz=2, min_gap_s=0.0))
    for seq in range(3):  # burst of two passes, the third waits for a token
        stream.offer_telemetry("d1", telem("d1", seq))
        stream.flush(0.0)
    assert len(drain(stream)) == 2
    assert stream.next_flush_at() == pytest.approx(0.5)
    assert not stream.flush(0.4)
    assert stream.flush(0.5)
    assert drain(stream)[0]["drones"]["d1"]["seq"] == 2


def test_events_waiting_go_out_together_in_order_and_never_coalesced() -> None:
    stream = synced(LiveLimits())
    count = MAX_EVENTS_PER_FRAME + 100
    for index in range(count):
        stream.offer_event(json.dumps({"event": "LogLine", "n": index}))
    frames = drain(stream)
    assert [len(f["events"]) for f in frames] == [MAX_EVENTS_PER_FRAME, 100]  # bounded frames
    assert [e["n"] for f in frames for e in f["events"]] == list(range(count))
    stream.offer_event('{"event":"later"}')
    assert drain(stream) == [{"type": "events", "events": [{"event": "later"}]}]


def test_a_forgotten_drone_leaves_no_pending_sample_and_comes_back_with_a_fresh_bucket() -> None:
    stream = synced(LiveLimits(max_rate_hz=2, min_gap_s=0.0))
    for seq in range(3):  # two pass with the burst; the third waits for a token
        stream.offer_telemetry("gone", telem("gone", seq))
        stream.offer_telemetry("kept", telem("kept", seq))
        stream.flush(0.0)
    drain(stream)
    source = CommandSource(SourceKind.USER, "admin")
    stream.offer_event(json.dumps(event_to_dict(DroneForgotten("gone", 1, source))))
    # Not every event naming it forgets a drone: a log line quoting the name does not.
    stream.offer_event(json.dumps({"event": "LogLine", "drone_id": "kept", "text": '"DroneForgotten"'}))
    assert stream.flush(0.5)
    frames = drain(stream)
    assert [e["event"] for e in frames[0]["events"]] == ["DroneForgotten", "LogLine"]
    assert [sorted(f["drones"]) for f in frames[1:]] == [["kept"]]  # gone's sample was not sent
    # Registered anew: a fresh bucket, the whole burst (the old one held a single token by now).
    for seq in (10, 11):
        stream.offer_telemetry("gone", telem("gone", seq))
        assert stream.flush(0.5)
    assert [f["drones"]["gone"]["seq"] for f in drain(stream)] == [10, 11]


def test_only_a_well_formed_forget_event_names_a_drone() -> None:
    assert forgotten_drone('{"event":"DroneForgotten","drone_id":"d1","at_ms":1}') == "d1"
    assert forgotten_drone('{"event":"DroneForgotten", broken') is None  # not JSON: no crash
    assert forgotten_drone('["DroneForgotten"]') is None
    assert forgotten_drone('{"event":"DroneForgotten","drone_id":7}') is None
    assert forgotten_drone('{"event":"LogLine","text":"\\"DroneForgotten\\""}') is None


def test_a_slow_client_loses_its_oldest_telemetry_and_is_told_how_much() -> None:
    stream = synced(LiveLimits(max_rate_hz=100, min_gap_s=0.0, max_backlog=3))
    stream.offer_event('{"event":"first"}')
    for tick in range(5):  # the client reads nothing meanwhile
        stream.offer_telemetry("d1", telem("d1", tick))
        stream.offer_telemetry("d2", telem("d2", tick))
        assert stream.flush(tick * 1.0)
    stream.offer_event('{"event":"last"}')
    frames = drain(stream)
    assert frames[0] == {"type": "events", "events": [{"event": "first"}]}
    assert frames[1] == {"type": "dropped", "count": 4, "total": 4}
    assert [f["drones"]["d1"]["seq"] for f in frames[2:5]] == [2, 3, 4]
    assert frames[5] == {"type": "events", "events": [{"event": "last"}]}
    assert stream.dropped_total == 4


def test_events_piling_up_mark_the_client_overflowed_instead_of_being_dropped() -> None:
    stream = synced(LiveLimits(max_events=3))
    for index in range(3):
        stream.offer_event(json.dumps({"n": index}))
    assert not stream.overflowed
    stream.offer_event('{"n":3}')
    assert stream.overflowed
    assert stream.backlog() == 3


def test_it_refuses_nonsensical_limits_by_name() -> None:
    with pytest.raises(ValueError, match="max_rate_hz"):
        LiveLimits(max_rate_hz=0)
    with pytest.raises(ValueError, match="max_backlog"):
        LiveLimits(max_backlog=0)


def test_offering_a_message_says_when_it_can_go_out() -> None:
    """A rate-limited drone's message waits for its token; a drone with a token only waits for the
    minimum gap, whatever the other pending drones wait for."""
    stream = synced(LiveLimits(max_rate_hz=2, min_gap_s=0.01))
    for seq, now in enumerate((0.0, 0.01)):  # the burst of two goes out; the bucket is empty
        stream.offer_telemetry("slow", telem("slow", seq))
        assert stream.flush(now)
    assert stream.offer_telemetry("slow", telem("slow", 2)) == pytest.approx(0.5)
    assert stream.next_flush_at() == pytest.approx(0.5)
    assert stream.offer_telemetry("fresh", telem("fresh", 3)) == pytest.approx(0.02)
    assert stream.flush(0.02)
    assert list(drain(stream)[-1]["drones"]) == ["fresh"]


# -- the snapshot first, and frames of bounded size ----------------------------------------------


def test_nothing_but_the_snapshot_goes_out_before_it() -> None:
    """Telemetry and events that arrive while the snapshot is read wait behind it: the snapshot
    comes first, then the events in order, then the newest telemetry of each drone."""
    stream = ClientStream(LiveLimits(max_rate_hz=5, min_gap_s=0.0), now=0.0)
    assert stream.offer_telemetry("d1", telem("d1", 1)) is None  # no flush is due before it
    stream.offer_event('{"event":"early"}')
    stream.offer_telemetry("d1", telem("d1", 2))
    assert stream.next_flush_at() is None
    assert not stream.flush(1.0)
    stream.offer_snapshot(snapshot_frames([drone_entry("d1", '{"record":null,"telemetry":null}')]))
    assert stream.next_flush_at() is not None
    assert stream.flush(1.0)
    frames = drain(stream)
    assert [f["type"] for f in frames] == ["snapshot", "events", "telemetry"]
    assert frames[2]["drones"]["d1"]["seq"] == 2


def test_a_later_snapshot_takes_its_place_in_order() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.0))
    stream.offer_event('{"event":"before"}')
    stream.offer_snapshot(snapshot_frames([]))
    stream.offer_event('{"event":"after"}')
    assert [f["type"] for f in drain(stream)] == ["events", "snapshot", "events"]


def test_telemetry_read_before_a_snapshot_is_replaced_by_it() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.0))
    stream.offer_telemetry("d1", telem("d1", 1))
    stream.drop_pending()
    assert stream.next_flush_at() is None
    assert stream.coalesced_total == 1


def test_a_large_snapshot_goes_in_bounded_parts_holding_every_drone_once() -> None:
    body = json.dumps({"record": {"pad": "r" * 700}, "telemetry": {"pad": "t" * 500}})
    ids = [f"d{i:04d}" for i in range(1000)]
    parts = snapshot_frames([drone_entry(drone_id, body) for drone_id in ids])
    assert len(parts) > 1
    assert all(len(text) <= MAX_FRAME_CHARS + 100 for text in parts)  # the envelope's few characters
    frames = [json.loads(text) for text in parts]
    assert [(f["part"], f["parts"]) for f in frames] == [(i, len(parts)) for i in range(1, len(parts) + 1)]
    assert [drone_id for f in frames for drone_id in f["drones"]] == ids


def test_a_large_telemetry_batch_goes_in_bounded_frames_with_every_sample() -> None:
    stream = synced(LiveLimits(max_rate_hz=5, min_gap_s=0.0))
    padding = "x" * 900
    for index in range(1000):
        stream.offer_telemetry(f"d{index:04d}", json.dumps({"seq": index, "pad": padding}))
    assert stream.flush(1.0)
    texts = []
    while (text := stream.pop_frame()) is not None:
        texts.append(text)
    assert len(texts) > 1 and all(len(text) <= MAX_FRAME_CHARS + 100 for text in texts)
    seqs = [m["seq"] for text in texts for m in json.loads(text)["drones"].values()]
    assert seqs == list(range(1000))


def test_large_events_go_in_bounded_frames() -> None:
    stream = synced(LiveLimits())
    for index in range(300):
        stream.offer_event(json.dumps({"event": "LogLine", "n": index, "text": "y" * 2000}))
    texts = []
    while (text := stream.pop_frame()) is not None:
        texts.append(text)
    assert len(texts) > 1 and all(len(text) <= MAX_FRAME_CHARS + 100 for text in texts)
    assert [e["n"] for text in texts for e in json.loads(text)["events"]] == list(range(300))
