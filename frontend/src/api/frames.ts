/**
 * The frames of /ws/fleet (docs/api.md, fleet/live/consumers.py), and a parser that refuses
 * anything else by name rather than letting an unexpected shape reach the map.
 */
import type { FleetEvent, Telemetry } from "../generated/protocol";
import type { DroneRecord } from "./types";

export interface SnapshotDrone {
  record: DroneRecord | null;
  telemetry: Telemetry | null;
}

/** One part of a snapshot: the fleet comes in `parts` consecutive frames, `part` 1 to `parts`,
 * each with a share of the drones (no frame comes between them). */
export interface SnapshotFrame {
  type: "snapshot";
  part: number;
  parts: number;
  drones: Record<string, SnapshotDrone>;
}

/** A whole snapshot, its parts put together (./snapshot.ts): every drone of the fleet. */
export interface Snapshot {
  drones: Record<string, SnapshotDrone>;
}

export interface TelemetryFrame {
  type: "telemetry";
  drones: Record<string, Telemetry>;
}

export interface EventsFrame {
  type: "events";
  events: FleetEvent[];
}

export interface DroppedFrame {
  type: "dropped";
  count: number;
  total: number;
}

/** The ground lost (ok: false) or regained (ok: true, a snapshot follows) its Redis subscription. */
export interface LiveStateFrame {
  type: "live";
  ok: boolean;
  detail?: string;
}

export type LiveFrame = SnapshotFrame | TelemetryFrame | EventsFrame | DroppedFrame | LiveStateFrame;

export class FrameError extends Error {
  constructor(message: string) {
    super(message);
    this.name = "FrameError";
  }
}

function isObject(value: unknown): value is Record<string, unknown> {
  return typeof value === "object" && value !== null && !Array.isArray(value);
}

function isCount(value: unknown): value is number {
  return typeof value === "number" && Number.isInteger(value) && value >= 1;
}

/** The frame in `text`, or a FrameError saying what was wrong with it. */
export function parseFrame(text: string): LiveFrame {
  let value: unknown;
  try {
    value = JSON.parse(text);
  } catch {
    throw new FrameError(`not JSON: ${text.slice(0, 80)}`);
  }
  if (!isObject(value)) throw new FrameError("not a JSON object");
  switch (value.type) {
    case "snapshot":
      if (!isObject(value.drones)) throw new FrameError("snapshot frame without a drones object");
      if (!isCount(value.parts) || !isCount(value.part) || value.part > value.parts) {
        throw new FrameError(`snapshot frame with part ${String(value.part)} of ${String(value.parts)}`);
      }
      return value as unknown as SnapshotFrame;
    case "telemetry":
      if (!isObject(value.drones)) throw new FrameError("telemetry frame without a drones object");
      return value as unknown as TelemetryFrame;
    case "events":
      if (!Array.isArray(value.events)) throw new FrameError("events frame without an events list");
      return value as unknown as EventsFrame;
    case "dropped":
      if (typeof value.count !== "number") throw new FrameError("dropped frame without a count");
      return value as unknown as DroppedFrame;
    case "live":
      if (typeof value.ok !== "boolean") throw new FrameError("live frame without ok");
      return value as unknown as LiveStateFrame;
    default:
      throw new FrameError(`unknown frame type ${JSON.stringify(value.type)}`);
  }
}
