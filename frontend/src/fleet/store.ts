/**
 * The fleet as the page knows it, fed by the websocket frames: a snapshot replaces everything
 * (keeping the trails, which stay true across a reconnection), telemetry updates positions, and
 * events update states, commands, missions and sensors. Views read it on their own schedule:
 * `version` changes on every update and `listVersion` when the list's rows change (a drone
 * arrives or leaves, its state or mission changes), so the map and the list redraw only when
 * needed, however many frames arrive. Listeners get each event, for the log and the panels.
 */
import type { EventsFrame, Snapshot, TelemetryFrame } from "../api/frames";
import type { DroneRecord } from "../api/types";
import type {
  CommandSource,
  CommandUpdateEvent,
  DroneState,
  FleetEvent,
  Telemetry,
} from "../generated/protocol";
import { Trail } from "./trail";

export interface CommandRef {
  cmd: string;
  cmdId: string | null;
  description: string;
  params: Record<string, unknown>;
}

export interface CommandStep {
  state: string;
  atMs: number;
  reason: string | null;
}

/** One command of a drone as the page saw it: who sent it and every status since. */
export interface CommandActivity {
  cmd: string;
  cmdId: string | null;
  description: string;
  source: CommandSource | null;
  steps: CommandStep[];
  terminal: boolean;
}

export interface TargetPoint {
  lat: number;
  lon: number;
  /** Metres above mean sea level, when the command gives one. */
  alt: number | null;
  cmd: string;
}

export interface DroneView {
  id: string;
  state: DroneState;
  telemetry: Telemetry | null;
  /** When the page last received telemetry of this drone (its own clock, ms). */
  receivedAtMs: number | null;
  mission: string | null;
  sensors: string[];
  errors: string[];
  warnings: string[];
  timedOut: boolean;
  currentCommand: CommandRef | null;
  queuedCommand: CommandRef | null;
  trail: Trail;
  activity: CommandActivity[];
}

const ACTIVITY_KEPT = 20;

export type EventListener = (event: FleetEvent) => void;

export class FleetStore {
  readonly drones = new Map<string, DroneView>();
  version = 0;
  listVersion = 0;
  /** Whether a snapshot arrived since the page opened. */
  synced = false;
  private readonly listeners = new Set<EventListener>();

  constructor(
    private readonly trailWindowMs: number,
    private readonly now: () => number = () => Date.now(),
  ) {}

  onEvent(listener: EventListener): () => void {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  }

  get(id: string): DroneView | undefined {
    return this.drones.get(id);
  }

  applySnapshot(snapshot: Snapshot): void {
    const seen = new Set<string>();
    for (const [id, entry] of Object.entries(snapshot.drones)) {
      seen.add(id);
      const view = this.view(id);
      if (entry.record !== null) this.applyRecord(view, entry.record);
      if (entry.telemetry !== null) this.applyOneTelemetry(view, entry.telemetry);
    }
    for (const id of [...this.drones.keys()]) {
      if (!seen.has(id)) this.drones.delete(id);
    }
    this.synced = true;
    this.changed(true);
  }

  applyTelemetry(frame: TelemetryFrame): void {
    let added = false;
    for (const [id, telemetry] of Object.entries(frame.drones)) {
      added = !this.drones.has(id) || added;
      this.applyOneTelemetry(this.view(id), telemetry);
    }
    this.changed(added);
  }

  applyEvents(frame: EventsFrame): void {
    let listChanged = false;
    for (const event of frame.events) {
      listChanged = this.applyEvent(event) || listChanged;
      for (const listener of this.listeners) listener(event);
    }
    this.changed(listChanged);
  }

  /** Where the drone is flying to: the current command's target, else the queued one's. */
  target(view: DroneView): TargetPoint | null {
    for (const command of [view.currentCommand, view.queuedCommand]) {
      if (command === null) continue;
      const { lat, lon, alt } = command.params;
      if (typeof lat === "number" && typeof lon === "number") {
        return { lat, lon, alt: typeof alt === "number" ? alt : null, cmd: command.cmd };
      }
    }
    return null;
  }

  private view(id: string): DroneView {
    let view = this.drones.get(id);
    if (view === undefined) {
      view = {
        id,
        state: "unknown",
        telemetry: null,
        receivedAtMs: null,
        mission: null,
        sensors: [],
        errors: [],
        warnings: [],
        timedOut: false,
        currentCommand: null,
        queuedCommand: null,
        trail: new Trail({ windowMs: this.trailWindowMs }),
        activity: [],
      };
      this.drones.set(id, view);
    }
    return view;
  }

  private applyRecord(view: DroneView, record: DroneRecord): void {
    view.state = record.state;
    view.mission = record.mission;
    view.sensors = record.sensors.map((s) => s.type).sort();
    view.errors = [...record.errors];
    view.warnings = [...record.warns];
    view.timedOut = record.timedOut;
    view.currentCommand = record.currentCommand === null ? null : { ...record.currentCommand };
    view.queuedCommand = record.queuedCommand === null ? null : { ...record.queuedCommand };
  }

  private applyOneTelemetry(view: DroneView, telemetry: Telemetry): void {
    view.telemetry = telemetry;
    const now = this.now();
    view.receivedAtMs = now;
    const { lat, lon, relative_alt: rel } = telemetry.position;
    view.trail.add(now, lat, lon, rel ?? Number.NaN, telemetry.speed);
  }

  /** Returns whether the list's rows changed. */
  private applyEvent(event: FleetEvent): boolean {
    if (event.event === "DroneForgotten") {
      return this.drones.delete(event.drone_id);
    }
    // The ground's, about no drone: the snapshot that follows it brings the fleet again.
    if (event.event === "LiveStateRebuilt") return false;
    const known = this.drones.has(event.drone_id);
    if (!known && event.drone_id === "") return false; // a ground event, not about a drone
    const view = this.view(event.drone_id);
    switch (event.event) {
      case "StateChanged":
        view.state = event.new;
        view.timedOut = event.new === "unknown" && view.telemetry !== null;
        return true;
      case "MissionChanged":
        view.mission = event.new;
        return true;
      case "SensorAttached":
        view.sensors = [...new Set([...view.sensors, event.sensor_type])].sort();
        return true;
      case "SensorLost":
        view.sensors = view.sensors.filter((s) => s !== event.sensor_type);
        return true;
      case "Reconnected":
        view.timedOut = false;
        view.currentCommand = null;
        view.queuedCommand = null;
        return true;
      case "CommandSent":
        this.activity(view, event.cmd, event.cmd_id, event.description).source = event.source;
        return false;
      case "CommandUpdate":
        this.applyCommandUpdate(view, event);
        return false;
      default:
        return !known;
    }
  }

  private applyCommandUpdate(view: DroneView, event: CommandUpdateEvent): void {
    const entry = this.activity(view, event.cmd, event.cmd_id, event.description);
    entry.steps.push({ state: event.state, atMs: event.at_ms, reason: event.reason });
    entry.terminal = entry.terminal || event.terminal;
    const ref: CommandRef = {
      cmd: event.cmd,
      cmdId: event.cmd_id,
      description: event.description,
      params: event.params ?? {},
    };
    const matches = (c: CommandRef | null): boolean =>
      c !== null && (event.cmd_id !== null && c.cmdId !== null ? c.cmdId === event.cmd_id : c.cmd === event.cmd);
    if (event.state === "start") {
      if (matches(view.queuedCommand)) view.queuedCommand = null;
      view.currentCommand = ref;
    } else if (event.state === "queued") {
      view.queuedCommand = ref;
    } else if (event.terminal) {
      // As the ground's updater: a failure or success ends the running command only by its id.
      const byIdOnly = event.state === "failure" || event.state === "success";
      const ends = (c: CommandRef | null): boolean =>
        c !== null && (byIdOnly ? event.cmd_id !== null && c.cmdId === event.cmd_id : matches(c));
      if (ends(view.currentCommand)) view.currentCommand = null;
      else if (ends(view.queuedCommand)) view.queuedCommand = null;
    }
  }

  private activity(view: DroneView, cmd: string, cmdId: string | null, description: string): CommandActivity {
    let entry = cmdId === null ? undefined : view.activity.find((a) => a.cmdId === cmdId);
    if (entry === undefined) {
      entry = { cmd, cmdId, description, source: null, steps: [], terminal: false };
      view.activity.push(entry);
      if (view.activity.length > ACTIVITY_KEPT) view.activity.shift();
    } else {
      entry.description = description;
    }
    return entry;
  }

  private changed(listChanged: boolean): void {
    this.version += 1;
    if (listChanged) this.listVersion += 1;
  }
}
