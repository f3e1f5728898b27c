import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/errors";
import type { RestClient } from "../api/rest";
import type { CommandUpdateEvent } from "../generated/protocol";
import { buildCommand, CommandTracker, InvalidCommand, newCommandId, type Progress, progressOf, sendTracked } from "./commands";
import { FleetStore } from "./store";

describe("buildCommand", () => {
  it("builds a go-to with the protocol's mode", () => {
    expect(buildCommand("goto", { lat: 40.6, lon: -8.6, alt: 20, yaw: null })).toEqual({
      mode: "action",
      cmd: "goto",
      lat: 40.6,
      lon: -8.6,
      alt: 20,
      yaw: null,
    });
    expect(buildCommand("cancel")).toEqual({ mode: "custom", cmd: "cancel" });
  });

  it("refuses parameters out of the protocol's bounds, naming each", () => {
    const error = (() => {
      try {
        buildCommand("goto", { lat: 91, lon: Number.NaN, speed: 0 });
      } catch (e) {
        return e as InvalidCommand;
      }
      throw new Error("no error");
    })();
    expect(error).toBeInstanceOf(InvalidCommand);
    expect(error.fieldErrors).toEqual({ lat: "must be at most 90", lon: "must be a number", speed: "must be more than 0" });
  });

  it("requires the required parameters and refuses unknown ones", () => {
    expect(() => buildCommand("turn", {})).toThrow("deg: is required");
    expect(() => buildCommand("takeoff", { altitude: 5 })).toThrow("altitude: not a parameter of takeoff");
    expect(() => buildCommand("takeoff", { alt: 0 })).toThrow("alt: must be more than 0");
  });

  it("leaves out optional parameters left empty", () => {
    expect(buildCommand("takeoff", { alt: null })).toEqual({ mode: "action", cmd: "takeoff" });
  });
});

describe("progressOf", () => {
  const event = (state: string, reason: string | null = null): CommandUpdateEvent => ({
    event: "CommandUpdate",
    drone_id: "d1",
    at_ms: 0,
    cmd: "takeoff",
    cmd_id: "c1",
    state,
    description: "Takeoff with altitude 5.0m",
    reason,
    terminal: state !== "start",
    params: {},
  });

  it("says what the drone reported, in words", () => {
    expect(progressOf(event("start"))).toEqual({ level: "info", text: "Started: Takeoff with altitude 5.0m", done: false });
    expect(progressOf(event("finish"))).toEqual({ level: "ok", text: "Finished", done: true });
    expect(progressOf(event("failure", "disarmed"))).toEqual({ level: "error", text: "Failed: disarmed", done: true });
  });
});

describe("newCommandId", () => {
  it("is unique and within the protocol's 64 characters", () => {
    const ids = new Set(Array.from({ length: 100 }, () => newCommandId(1_700_000_000_000)));
    expect(ids.size).toBe(100);
    for (const id of ids) expect(id.length).toBeLessThanOrEqual(64);
  });
});

describe("sendTracked", () => {
  const event = (cmdId: string, state: string): CommandUpdateEvent => ({
    event: "CommandUpdate",
    drone_id: "d1",
    at_ms: 0,
    cmd: "arm",
    cmd_id: cmdId,
    state,
    description: "Arm",
    reason: null,
    terminal: state !== "start",
    params: {},
  });

  function setUp(answer: (cmdId: string) => void) {
    const store = new FleetStore(60_000);
    const tracker = new CommandTracker(store);
    const rest = {
      command: async (_id: string, body: { cmdId?: string }) => {
        answer(body.cmdId!);
        return { cmdId: body.cmdId! };
      },
    } as unknown as RestClient;
    const reports: string[] = [];
    return { store, tracker, rest, reports, report: (p: Progress) => reports.push(p.text) };
  }

  it("resolves with the drone's answer even when it came before the HTTP response", async () => {
    vi.useFakeTimers();
    try {
      let store: FleetStore | null = null;
      const t = setUp((cmdId) => store!.applyEvents({ type: "events", events: [event(cmdId, "success")] }));
      store = t.store;
      const done = await sendTracked(t.rest, t.tracker, "d1", { mode: "action", cmd: "arm" }, t.report, 15_000);
      expect(done).toEqual({ level: "ok", text: "Done", done: true });
      vi.advanceTimersByTime(20_000); // the answer deadline has nothing left to say
      expect(t.reports).toEqual(["Sending…", "Done"]);
    } finally {
      vi.useRealTimers();
    }
  });

  it("gives up with a failure of its own when no answer comes in time", async () => {
    vi.useFakeTimers();
    try {
      const t = setUp(() => undefined);
      const sending = sendTracked(t.rest, t.tracker, "d1", { mode: "action", cmd: "arm" }, t.report, 15_000);
      await vi.advanceTimersByTimeAsync(15_000);
      expect(await sending).toEqual({ level: "error", text: "No answer from d1 within 15 s", done: true });
    } finally {
      vi.useRealTimers();
    }
  });

  it("reports the API's refusal in words", async () => {
    const t = setUp(() => undefined);
    t.rest.command = async () => {
      throw new ApiError(409, { code: "drone_manual_mode", detail: "d1 cannot take 'arm': a pilot is flying it manually" });
    };
    const done = await sendTracked(t.rest, t.tracker, "d1", { mode: "action", cmd: "arm" }, t.report);
    expect(done.level).toBe("error");
    expect(done.text).toBe("Refused: a pilot is flying the drone manually. D1 cannot take 'arm': a pilot is flying it manually.");
  });
});
