/**
 * Errors of the REST API as the client sees them, and their explanation in words for the
 * operator: the server's `detail` is already a sentence naming the drone and the reason
 * (fleet/api/exceptions.py); this adds what the HTTP status means for the person at the screen.
 */
import type { ConflictCode } from "../generated/protocol";

export interface ErrorBody {
  code?: string;
  detail?: string;
  errors?: Record<string, string[]> | string[];
  droneId?: string;
  missionId?: string;
}

export class ApiError extends Error {
  readonly status: number;
  readonly code: string;
  readonly detail: string;
  readonly fieldErrors: Record<string, string[]>;
  readonly retryAfterS: number | null;

  constructor(status: number, body: ErrorBody, retryAfterS: number | null = null) {
    const detail = body.detail ?? `HTTP ${status}`;
    super(detail);
    this.name = "ApiError";
    this.status = status;
    this.code = body.code ?? `http_${status}`;
    this.detail = detail;
    this.fieldErrors = body.errors !== undefined && !Array.isArray(body.errors) ? body.errors : {};
    this.retryAfterS = retryAfterS;
  }
}

/** The request never got an answer (the ground station is down, or the network is). */
export class NetworkError extends Error {
  constructor(cause: unknown) {
    super(`the ground station did not answer (${cause instanceof Error ? cause.message : String(cause)})`);
    this.name = "NetworkError";
  }
}

const CONFLICT_HEADLINES: Record<ConflictCode, string> = {
  drone_conflict: "The drone cannot take this command now",
  drone_timed_out: "Refused: the ground has lost contact with the drone",
  drone_error_state: "Refused: the drone is in error state",
  drone_manual_mode: "Refused: a pilot is flying the drone manually",
  drone_assigned_to_mission: "Refused: a mission controls this drone",
  drone_not_in_mission: "Refused: the drone is not in this mission",
  drone_not_assignable: "Refused: the drone cannot be assigned",
  drone_not_forgettable: "Refused: the drone cannot be forgotten now",
};

/** One or two sentences for a person: what happened and why. */
export function describeError(error: unknown): string {
  if (error instanceof ApiError) {
    switch (error.status) {
      case 400: {
        const fields = Object.entries(error.fieldErrors).map(([f, m]) => `${f}: ${m.join(", ")}`);
        return `Invalid command — ${fields.length > 0 ? fields.join("; ") : error.detail}`;
      }
      case 401:
        return "Not logged in any more: log in again.";
      case 403:
        return `Not allowed: ${error.detail}`;
      case 404:
        return `Unknown drone: ${error.detail}`;
      case 409: {
        const headline = CONFLICT_HEADLINES[error.code as ConflictCode] ?? CONFLICT_HEADLINES.drone_conflict;
        return `${headline}. ${capitalise(error.detail)}.`;
      }
      case 429:
        return `Too many commands: wait ${error.retryAfterS ?? 1} s and try again.`;
      case 503:
        return `The ground station cannot reach the drones: ${error.detail}.`;
      default:
        return `The ground station answered ${error.status}: ${error.detail}`;
    }
  }
  if (error instanceof Error) {
    return capitalise(error.message);
  }
  return String(error);
}

function capitalise(text: string): string {
  return text.length === 0 ? text : text[0]!.toUpperCase() + text.slice(1);
}
