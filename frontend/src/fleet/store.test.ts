import { describe, expect, it } from "vitest";
import type { DroneRecord } from "../api/types";
import type { FleetEvent, Telemetry } from "../generated/protocol";
import { FleetStore } from "./store";

function telemetry(id: string, lat = 40.6335, lon = -8.6608): Telemetry {
  return {
    droneId: id,
    timestamp: 1,
    armed: false,
    battery: { remaining_percent: 0.9, voltage: 12.1 },
    flight_mode: "hold",
    gpsInfo: { fixType: "fix_3d", satellites: 10 },
    heading: 90,
    healthFail: [],
    home: { lat, lon, alt: 8 },
    landed_state: "on_ground",
    position: { lat, lon, alt: 8, relative_alt: 0 },
    speed: 0,
  };
}

function record(id: string, extra: Partial<DroneRecord> = {}): DroneRecord {
  return {
    droneId: id,
    registered: 0,
    lastMessage: 0,
    state: "ready",
    timedOut: false,
    manual: false,
    currentCommand: null,
    queuedCommand: null,
    errors: [],
    warns: [],
    battery: "ok",
    sensors: [{ type: "temperature", value: 20, timestamp: 0, lastSeen: 0 }],
    mission: null,
    missionEndRequested: false,
    revision: 1,
    ...extra,
  };
}

const update = (state: string, extra: Record<string, unknown> = {}): FleetEvent =>
  ({
    event: "CommandUpdate",
    drone_id: "d1",
    at_ms: 5,
    cmd: "goto",
    cmd_id: "c1",
    state,
    description: "Go to 40.634000, -8.661000 at 20.0m",
    reason: null,
    terminal: ["finish", "failure", "cancel", "stop", "success"].includes(state),
    params: { lat: 40.634, lon: -8.661, alt: 20 },
    ...extra,
  }) as FleetEvent;

describe("FleetStore", () => {
  it("takes every drone of a snapshot and drops the drones it no longer lists", () => {
    const store = new FleetStore(60_000, () => 1000);
    store.applySnapshot({ drones: { d1: { record: record("d1"), telemetry: telemetry("d1") }, d2: { record: null, telemetry: null } } });
    expect([...store.drones.keys()]).toEqual(["d1", "d2"]);
    expect(store.get("d1")!.sensors).toEqual(["temperature"]);
    store.applySnapshot({ drones: { d1: { record: record("d1"), telemetry: telemetry("d1") } } });
    expect([...store.drones.keys()]).toEqual(["d1"]);
    expect(store.synced).toBe(true);
  });

  it("keeps a drone's trail across a reconnection's snapshot", () => {
    let now = 0;
    const store = new FleetStore(60_000, () => now);
    store.applyTelemetry({ type: "telemetry", drones: { d1: telemetry("d1", 40.6335) } });
    now = 3000;
    store.applyTelemetry({ type: "telemetry", drones: { d1: telemetry("d1", 40.6336) } });
    store.applySnapshot({ drones: { d1: { record: record("d1"), telemetry: telemetry("d1", 40.6336) } } });
    expect(store.get("d1")!.trail.length).toBe(2);
  });

  it("changes the list's version on a state change but not on telemetry of known drones", () => {
    const store = new FleetStore(60_000);
    store.applyTelemetry({ type: "telemetry", drones: { d1: telemetry("d1") } });
    const list = store.listVersion;
    store.applyTelemetry({ type: "telemetry", drones: { d1: telemetry("d1") } });
    expect(store.listVersion).toBe(list);
    store.applyEvents({ type: "events", events: [{ event: "StateChanged", drone_id: "d1", at_ms: 1, old: "ready", new: "active" }] });
    expect(store.get("d1")!.state).toBe("active");
    expect(store.listVersion).toBe(list + 1);
  });

  it("follows a goto from its start to its finish, with its target while it runs", () => {
    const store = new FleetStore(60_000);
    store.applyTelemetry({ type: "telemetry", drones: { d1: telemetry("d1") } });
    store.applyEvents({ type: "events", events: [update("start")] });
    const view = store.get("d1")!;
    expect(store.target(view)).toEqual({ lat: 40.634, lon: -8.661, alt: 20, cmd: "goto" });
    store.applyEvents({ type: "events", events: [update("finish")] });
    expect(view.currentCommand).toBeNull();
    expect(store.target(view)).toBeNull();
    expect(view.activity[0]!.steps.map((s) => s.state)).toEqual(["start", "finish"]);
  });

  it("does not end the running command on a failure of another command", () => {
    const store = new FleetStore(60_000);
    store.applyEvents({ type: "events", events: [update("start")] });
    store.applyEvents({ type: "events", events: [update("failure", { cmd: "takeoff", cmd_id: "c2", reason: "busy" })] });
    expect(store.get("d1")!.currentCommand?.cmdId).toBe("c1");
  });

  it("records who sent a command, and forgets a forgotten drone", () => {
    const store = new FleetStore(60_000);
    const events: FleetEvent[] = [
      { event: "CommandSent", drone_id: "d1", at_ms: 1, cmd: "land", cmd_id: "c9", description: "Land", source: { kind: "user", name: "olga", missionId: null } },
    ];
    store.applyEvents({ type: "events", events });
    expect(store.get("d1")!.activity[0]!.source?.name).toBe("olga");
    store.applyEvents({ type: "events", events: [{ event: "DroneForgotten", drone_id: "d1", at_ms: 2, source: { kind: "user", name: "admin", missionId: null } }] });
    expect(store.get("d1")).toBeUndefined();
  });

  it("hands every event to its listeners, in order", () => {
    const store = new FleetStore(60_000);
    const seen: string[] = [];
    store.onEvent((e) => seen.push(e.event));
    store.applyEvents({ type: "events", events: [update("start"), update("finish")] });
    expect(seen).toEqual(["CommandUpdate", "CommandUpdate"]);
  });

  it("takes the ground's LiveStateRebuilt for no drone", () => {
    const store = new FleetStore(60_000, () => 1000);
    const rebuilt = { event: "LiveStateRebuilt", at_ms: 1, drones: 3 } as FleetEvent;
    store.applyEvents({ type: "events", events: [rebuilt] });
    expect(store.drones.size).toBe(0);
    expect(store.listVersion).toBe(0);
  });
});
