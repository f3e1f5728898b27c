from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from agent.geo import haversine_m
from agent.launch.plan import (
    LaunchError,
    drone_id_for,
    fc_port,
    plan_default,
    plan_from_entries,
    plan_from_file,
    sensor_config,
    write_configs,
)
from agent.protocol.keystore import Keystore
from agent.sensors.config import validate_sensor_config

#: A fleet file of the earlier platform, verbatim: keys this one ignores (``showGUI``) must not stop it.
LEGACY_FLEET_FILE = """\
- simulator:
    showGUI: false
    coords:
      lat: 40.633490
      lon: -8.660815
      alt: 8.2
  fleetman:
    id: drone01
    telemetryRateMs: 200
    maxSpeed: 5
    takeoffAltitude: 5
- simulator:
    showGUI: false
    coords:
      lat: 40.633347
      lon: -8.660358
      alt: 8.4
  fleetman:
    id: drone02
    telemetryRateMs: 200
    maxSpeed: 5
    takeoffAltitude: 10
"""


def test_it_reads_a_fleet_file_of_the_earlier_platform(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yml"
    path.write_text(LEGACY_FLEET_FILE)
    plan = plan_from_file(path)
    assert [d.drone_id for d in plan.drones] == ["drone01", "drone02"]
    first, second = plan.drones
    assert (second.lat, second.lon, second.alt) == (40.633347, -8.660358, 8.4)
    assert first.agent_config == {
        "telemetryRateMs": 200,
        "maxSpeed": 5,
        "takeoffAltitude": 5,
        "port": "udp://127.0.0.1:14540",
    }
    assert second.agent_config["port"] == "udp://127.0.0.1:14541"
    assert second.agent_config["takeoffAltitude"] == 10


def test_show_gui_is_ignored_with_a_warning_and_not_passed_on(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yml"
    path.write_text(LEGACY_FLEET_FILE)
    plan = plan_from_file(path)
    assert plan.warnings == (
        f"{path}: [0].simulator.showGUI is ignored: the bundled simulator has no GUI",
        f"{path}: [1].simulator.showGUI is ignored: the bundled simulator has no GUI",
    )
    assert all("showGUI" not in d.simulator for d in plan.drones)


def test_ports_follow_each_autopilots_sitl_convention() -> None:
    assert fc_port("px4", 0, 14540, 5760) == "udp://127.0.0.1:14540"
    assert fc_port("px4", 3, 14540, 5760) == "udp://127.0.0.1:14543"
    assert fc_port("ardupilot", 0, 14540, 5760) == "tcp://127.0.0.1:5760"
    assert fc_port("ardupilot", 2, 14540, 5760) == "tcp://127.0.0.1:5780"


def test_a_mixed_fleet_gets_each_drone_its_autopilots_port() -> None:
    plan = plan_from_entries(
        [{"simulator": {"autopilot": "ardupilot"}}, {}, {"fleetman": {"id": "scout"}}],
        default_autopilot="px4",
        udp_base=20000,
        tcp_base=21000,
    )
    assert [(d.drone_id, d.autopilot, d.fc_port) for d in plan.drones] == [
        ("drone01", "ardupilot", "tcp://127.0.0.1:21000"),
        ("drone02", "px4", "udp://127.0.0.1:20001"),
        ("scout", "px4", "udp://127.0.0.1:20002"),
    ]
    assert [d.simulator["autopilot"] for d in plan.drones] == ["ardupilot", "px4", "px4"]


def test_minus_n_spreads_drones_a_few_metres_apart_near_the_default_spawn() -> None:
    plan = plan_default(3, default_autopilot="ardupilot")
    assert [d.drone_id for d in plan.drones] == ["drone01", "drone02", "drone03"]
    assert all(d.autopilot == "ardupilot" for d in plan.drones)
    first = plan.drones[0]
    assert haversine_m(first.lat, first.lon, 40.633490, -8.660815) < 1.0
    assert first.alt == pytest.approx(8.2)
    for a, b in zip(plan.drones, plan.drones[1:], strict=False):
        assert 1.0 < haversine_m(a.lat, a.lon, b.lat, b.lon) < 10.0


def test_drone_ids_grow_a_digit_for_large_fleets() -> None:
    assert drone_id_for(0, 9) == "drone01"
    assert drone_id_for(99, 150) == "drone100"
    assert drone_id_for(4, 150) == "drone005"


@pytest.mark.parametrize(
    ("entries", "message"),
    [
        ([], "must be a non-empty list"),
        ({"simulator": {}}, "must be a non-empty list"),
        (["drone01"], "[0]: must be a mapping"),
        ([{"simulatr": {}}], "[0].simulatr: unknown key"),
        ([{"fleetman": {"id": "drone01", "port": "udp://:14540"}}], "[0].fleetman.port: set automatically"),
        ([{"fleetman": {"id": "a"}}, {"fleetman": {"id": "a"}}],
         "[1].fleetman.id: a is already used by entry [0]"),
        ([{"fleetman": {"id": "no spaces"}}], "[0].fleetman.id: 'no spaces' is not a drone id"),
        ([{"fleetman": {"id": "d1", "maxSpeed": -1}}], "[0].fleetman: key maxSpeed"),
        ([{"fleetman": {"id": "d1", "maxSpeeed": 3}}], "[0].fleetman: unknown key maxSpeeed"),
        ([{"simulator": {"coords": {"lat": 95}}}], "[0].simulator.coords.lat"),
        ([{"simulator": {"autopilot": "betaflight"}}], "[0].simulator.autopilot"),
        ([{"simulator": "px4"}], "[0].simulator: must be a mapping"),
    ],
)  # fmt: skip
def test_it_refuses_a_bad_fleet_naming_the_entry_and_key(entries: object, message: str) -> None:
    with pytest.raises(LaunchError) as excinfo:
        plan_from_entries(entries, "fleet.yml")
    assert str(excinfo.value).startswith("fleet.yml: ")
    assert message in str(excinfo.value)


def test_it_refuses_ports_beyond_65535() -> None:
    with pytest.raises(LaunchError, match="--tcp-base 65000"):
        plan_default(100, tcp_base=65000)
    with pytest.raises(LaunchError, match="between 1 and 254 vehicles"):
        plan_default(300)


def test_unreadable_and_invalid_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match=r"nope\.yml: cannot read the file"):
        plan_from_file(tmp_path / "nope.yml")
    bad = tmp_path / "bad.yml"
    bad.write_text("- simulator: [\n")
    with pytest.raises(LaunchError, match=r"bad\.yml: invalid YAML at line \d+"):
        plan_from_file(bad)


def test_the_default_sensor_follows_its_drone_with_a_heat_source_near_the_spawn() -> None:
    plan = plan_from_entries([{"fleetman": {"id": "d7", "telemetryTopic": "/t7", "sensorTopic": "/s7"}}])
    config = sensor_config(plan.drones[0])
    sensor = validate_sensor_config(config)
    assert (sensor.drone_id, sensor.telem_topic, sensor.sensor_topic) == ("d7", "/t7", "/s7")
    (source,) = sensor.heat_sources
    drone = plan.drones[0]
    distance = haversine_m(drone.lat, drone.lon, source.lat_deg, source.lon_deg)
    assert 5.0 < distance < source.radius_m, "the spawn should be inside the heat source, off its centre"


def test_written_configs_are_what_the_simulator_agents_and_sensors_read(tmp_path: Path) -> None:
    from agent.config import load_config
    from agent.sensors.config import load_sensor_config
    from agent.sim.config import load_fleet

    path = tmp_path / "fleet.yml"
    path.write_text(LEGACY_FLEET_FILE)
    plan = plan_from_file(path)
    written = write_configs(plan, tmp_path / "work", sensors=True, keystore=Keystore(tmp_path / "keys"))
    vehicles = load_fleet(written.simulator)
    assert [(v.lat, v.lon, v.autopilot) for v in vehicles] == [
        (40.633490, -8.660815, "px4"),
        (40.633347, -8.660358, "px4"),
    ]
    agent = load_config(written.agents["drone02"])
    assert (agent.port, agent.takeoff_altitude_m, agent.telemetry_rate_ms) == (
        "udp://127.0.0.1:14541",
        10.0,
        200,
    )
    sensor = load_sensor_config(written.sensors["drone01"])
    assert sensor.drone_id == "drone01"
    keystore = Keystore(tmp_path / "keys")
    # Each drone signs with its own key from the keystore the ground reads, and knows the ground's.
    assert agent.key_file == keystore.drone_key("drone02").resolve()
    assert agent.ground_key_file == keystore.ground_pub.resolve()
    assert sensor.key_file == keystore.drone_key("drone01").resolve()
    assert keystore.drone_keys("drone01")[0].key_id == "drone01@1"
    assert keystore.drone_keys("drone01")[0].secret != keystore.drone_keys("drone02")[0].secret
    assert oct(keystore.drone_key("drone01").stat().st_mode & 0o777) == "0o600"
    assert "showGUI" not in yaml.safe_load(written.simulator.read_text())[0]["simulator"]
