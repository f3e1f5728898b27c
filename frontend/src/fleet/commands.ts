/**
 * Commands from the browser: built and checked against the protocol's catalogue (the bounds of
 * agent/protocol/schemas.py, generated into ../generated/protocol.ts) before they are sent, sent
 * with an id chosen here so that their statuses can be followed from the first one, and their
 * progress put in words as the websocket reports it.
 */
import type { RestClient } from "../api/rest";
import { describeError } from "../api/errors";
import { COMMANDS, type CommandBody, type CommandName, type CommandUpdateEvent } from "../generated/protocol";
import type { FleetStore } from "./store";

export type Params = Record<string, number | null>;

export class InvalidCommand extends Error {
  constructor(readonly fieldErrors: Record<string, string>) {
    super(Object.entries(fieldErrors).map(([field, message]) => `${field}: ${message}`).join("; "));
    this.name = "InvalidCommand";
  }
}

/** The command body, or InvalidCommand naming every parameter out of its bounds. */
export function buildCommand(cmd: CommandName, params: Params = {}): CommandBody {
  const spec = COMMANDS[cmd];
  const errors: Record<string, string> = {};
  const body: Record<string, unknown> = { mode: spec.mode, cmd };
  for (const [name, value] of Object.entries(params)) {
    const bounds = spec.params[name];
    if (bounds === undefined) {
      errors[name] = `not a parameter of ${cmd}`;
      continue;
    }
    if (value === null) {
      if (bounds.nullable) body[name] = null;
      continue;
    }
    if (!Number.isFinite(value)) {
      errors[name] = "must be a number";
    } else if (bounds.minimum !== undefined && value < bounds.minimum) {
      errors[name] = `must be at least ${bounds.minimum}`;
    } else if (bounds.exclusiveMinimum !== undefined && value <= bounds.exclusiveMinimum) {
      errors[name] = `must be more than ${bounds.exclusiveMinimum}`;
    } else if (bounds.maximum !== undefined && value > bounds.maximum) {
      errors[name] = `must be at most ${bounds.maximum}`;
    } else {
      body[name] = value;
    }
  }
  for (const name of spec.required) {
    if (!(name in body) && !(name in errors)) errors[name] = "is required";
  }
  if (Object.keys(errors).length > 0) throw new InvalidCommand(errors);
  return body as unknown as CommandBody;
}

let counter = 0;

/** A command id unique to this page: "web-<time>-<n>" (1-64 characters, as the protocol asks). */
export function newCommandId(now: number = Date.now()): string {
  counter += 1;
  return `web-${now.toString(36)}-${counter.toString(36)}`;
}

export type ProgressLevel = "pending" | "info" | "ok" | "error";

export interface Progress {
  level: ProgressLevel;
  text: string;
  /** The command will report nothing more. */
  done: boolean;
}

const STATE_WORDS: Record<string, [string, ProgressLevel]> = {
  start: ["Started", "info"],
  queued: ["Queued until the takeoff ends", "info"],
  finish: ["Finished", "ok"],
  success: ["Done", "ok"],
  cancel: ["Cancelled", "error"],
  stop: ["Stopped", "info"],
  failure: ["Failed", "error"],
};

/** "Started: Takeoff with altitude 5.0m", "Failed: disarmed". */
export function progressOf(event: CommandUpdateEvent): Progress {
  const [verb, level] = STATE_WORDS[event.state] ?? [event.state, "info"];
  const what = event.reason ?? (event.state === "start" || event.state === "queued" ? event.description : null);
  return { level, text: what === null ? verb : `${verb}: ${what}`, done: event.terminal };
}

/** Hands each status of a command to whoever sent it, by its cmdId. */
export class CommandTracker {
  private readonly watchers = new Map<string, (event: CommandUpdateEvent) => void>();

  constructor(store: FleetStore) {
    store.onEvent((event) => {
      if (event.event !== "CommandUpdate" || event.cmd_id === null) return;
      const watcher = this.watchers.get(event.cmd_id);
      if (watcher === undefined) return;
      watcher(event);
      if (event.terminal) this.watchers.delete(event.cmd_id);
    });
  }

  watch(cmdId: string, watcher: (event: CommandUpdateEvent) => void): () => void {
    this.watchers.set(cmdId, watcher);
    return () => this.watchers.delete(cmdId);
  }
}

/**
 * Send `body` to `droneId` and report its progress: sending, then the API's refusal in words
 * (400/409 ...) or "Sent", then each status the drone reports. The promise resolves with the
 * refusal or the last status; with `answerWithinMs`, with a failure of its own if no last status
 * came by then (later statuses are still reported).
 */
export function sendTracked(
  rest: RestClient,
  tracker: CommandTracker,
  droneId: string,
  body: CommandBody,
  report: (progress: Progress) => void,
  answerWithinMs = 0,
): Promise<Progress> {
  return new Promise((resolve) => {
    const cmdId = newCommandId();
    let heard = false;
    let settled = false;
    let timer: number | null = null;
    const finish = (progress: Progress): void => {
      if (settled) return;
      settled = true;
      if (timer !== null) clearTimeout(timer);
      resolve(progress);
    };
    const stop = tracker.watch(cmdId, (event) => {
      heard = true;
      const progress = progressOf(event);
      report(progress);
      if (progress.done) finish(progress);
    });
    report({ level: "pending", text: "Sending…", done: false });
    rest.command(droneId, { ...body, cmdId }).then(
      () => {
        // The drone may have answered before the HTTP response came back: keep its word then.
        if (!heard) report({ level: "pending", text: "Sent, waiting for the drone…", done: false });
        if (answerWithinMs > 0 && !settled) {
          timer = setTimeout(() => {
            const text = `No answer from ${droneId} within ${Math.round(answerWithinMs / 1000)} s`;
            const progress: Progress = { level: "error", text, done: true };
            report(progress);
            finish(progress);
          }, answerWithinMs) as unknown as number;
        }
      },
      (error: unknown) => {
        stop();
        const progress: Progress = { level: "error", text: describeError(error), done: true };
        report(progress);
        finish(progress);
      },
    );
  });
}
