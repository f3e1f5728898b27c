from __future__ import annotations

import json

from fleet.domain.events import CommandSource, SourceKind, event_to_dict
from fleet.domain.tests.factories import command, command_status, flying, make_updater, sensor, system_status


def test_every_event_the_updater_produces_serialises_to_json() -> None:
    updater, clock = make_updater(drone_timeout_ms=1000, sensor_timeouts_ms={"temperature": 500})
    events = updater.apply_telemetry(flying(clock))
    events += updater.assign_mission("drone01", "m1")
    events += updater.apply_sensor(sensor(clock))
    bob = CommandSource(SourceKind.USER, "bob")
    events += updater.record_command(command(clock, "land", cmdId="c1"), bob)
    events += updater.apply_status(command_status(clock, "land", "start", cmdId="c1"))
    events += updater.apply_telemetry(flying(clock, battery=0.01))
    events += updater.tick(clock.advance(2000))
    events += updater.apply_status(system_status(clock, "connect"))
    events += updater.release_mission("drone01", "m1")
    names = {type(e).__name__ for e in events}
    assert names == {
        "Registered", "StateChanged", "MissionChanged", "LogLine", "SensorAttached", "CommandSent",
        "CommandUpdate", "CriticalBatteryReturn", "MissionEndRequested", "SensorLost", "Reconnected",
    }  # fmt: skip
    for event in events:
        body = json.loads(json.dumps(event_to_dict(event)))
        assert body["event"] == type(event).__name__
        assert body["drone_id"] == "drone01"
    sent = next(event_to_dict(e) for e in events if type(e).__name__ == "CommandSent")
    assert sent["source"] == {"kind": "user", "name": "bob", "missionId": None}
