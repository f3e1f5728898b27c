import { describe, expect, it } from "vitest";
import type { CommandUpdateEvent } from "../generated/protocol";
import { buildCommand, InvalidCommand, newCommandId, progressOf } from "./commands";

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
