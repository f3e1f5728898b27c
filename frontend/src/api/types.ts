/**
 * Shapes of the REST documents and of the drone record on the websocket. The protocol's own
 * shapes (telemetry, commands, events) are generated from the Python declarations
 * (../generated/protocol.ts); these two are written here, and the compiler checks their keys
 * against the generated key lists so that a field added on the Python side is not missed.
 */
import type {
  DroneError,
  DroneInfoKey,
  DroneRecordKey,
  DroneState,
  DroneWarning,
  Telemetry,
} from "../generated/protocol";

/** A command the drone reported as started or queued, as the record keeps it. */
export interface RecordedCommand {
  cmd: string;
  cmdId: string | null;
  state: "start" | "queued";
  description: string;
  params: Record<string, unknown>;
  timestamp: number;
}

export interface RecordedSensor {
  type: string;
  value: unknown;
  timestamp: number;
  lastSeen: number;
}

/** `Drone.to_record()` of fleet/domain/drone.py: the `record` of a websocket snapshot (its
 * telemetry is the snapshot's `telemetry`, beside it). */
export interface DroneRecord {
  droneId: string;
  registered: number;
  lastMessage: number | null;
  state: DroneState;
  timedOut: boolean;
  manual: boolean;
  currentCommand: RecordedCommand | null;
  queuedCommand: RecordedCommand | null;
  errors: DroneError[];
  warns: DroneWarning[];
  battery: "ok" | "low" | "critical";
  sensors: RecordedSensor[];
  mission: string | null;
  missionEndRequested: boolean;
  revision: number;
}

/** `info` of GET /api/drones/{id}. */
export interface DroneInfo {
  droneId: string;
  state: DroneState;
  currentCommand: { cmd: string; cmdId: string | null; description: string; timestamp: number } | null;
  queuedCommand: string | null;
  sensors: string[];
  assignableToMission: boolean;
  mission: string | null;
  errors: DroneError[];
  warns: DroneWarning[];
  lastMessage: number | null;
}

export interface SensorReading {
  type: string;
  timestamp: number;
  value: unknown;
}

/** One drone of GET /api/drones and GET /api/drones/{id}. */
export interface DroneDocument {
  info: DroneInfo;
  telem: Telemetry | null;
  sensors: SensorReading[];
}

export interface CommandAccepted {
  cmdId: string;
  status?: Record<string, unknown> | null;
}

// Compile-time checks: each fails to type-check when the keys differ from Python's.
type Same<A, B> = [A] extends [B] ? ([B] extends [A] ? true : false) : false;
const recordKeysMatch: Same<keyof DroneRecord, DroneRecordKey> = true;
const infoKeysMatch: Same<keyof DroneInfo, DroneInfoKey> = true;
export const KEY_CHECKS = [recordKeysMatch, infoKeysMatch] as const;
