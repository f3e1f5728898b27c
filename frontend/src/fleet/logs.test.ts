import { describe, expect, it } from "vitest";
import type { LogLineEvent } from "../generated/protocol";
import { entryOfEvent, LogBook, LogClock, parseLogLine } from "./logs";

const ALL = { levels: new Set(["info", "warn", "error"] as const), drones: new Set<string>() };

describe("log lines", () => {
  it("parses a line of GET /api/drones/logs with its sender", () => {
    expect(parseLogLine("2021-01-24 17:04:15,369 INFO drone01 - Sent takeoff with altitude 5.0m (by user olga)")).toEqual({
      time: "2021-01-24 17:04:15,369",
      level: "info",
      drone: "drone01",
      text: "Sent takeoff with altitude 5.0m (by user olga)",
      sender: "user olga",
    });
    expect(parseLogLine("not a log line")).toBeNull();
  });

  it("writes a live event's time as the history does, in the server's zone", () => {
    const clock = new LogClock("Europe/Lisbon");
    const event: LogLineEvent = {
      event: "LogLine",
      drone_id: "drone01",
      at_ms: Date.UTC(2021, 6, 1, 12, 0, 0, 7),
      level: "warn",
      text: "Low battery level (20%)",
      source: null,
    };
    expect(entryOfEvent(event, clock).time).toBe("2021-07-01 13:00:00,007");
    expect(entryOfEvent({ ...event, source: { kind: "mission", name: "m1", missionId: "m1" } }, clock).sender).toBe(
      "mission m1",
    );
  });
});

describe("LogBook", () => {
  const line = (time: string, text: string, drone = "d1", level = "INFO") =>
    parseLogLine(`2024-01-01 ${time},000 ${level} ${drone} - ${text}`)!;

  it("shows the newest first, history below the live lines, without duplicates", () => {
    const book = new LogBook();
    book.addLive([line("10:00:05", "Start takeoff"), line("10:00:06", "Finish takeoff")]);
    book.addHistory([line("10:00:01", "Registered"), line("10:00:05", "Start takeoff")]);
    expect(book.select(ALL, 10).map((e) => e.text)).toEqual(["Finish takeoff", "Start takeoff", "Registered"]);
  });

  it("filters by level and drone", () => {
    const book = new LogBook();
    book.addLive([line("10:00:01", "a", "d1"), line("10:00:02", "b", "d2", "WARN"), line("10:00:03", "c", "d2")]);
    expect(book.select({ levels: new Set(["warn"]), drones: new Set() }, 10).map((e) => e.text)).toEqual(["b"]);
    expect(book.select({ levels: ALL.levels, drones: new Set(["d2"]) }, 10).map((e) => e.text)).toEqual(["c", "b"]);
  });

  it("keeps at most its capacity, dropping the oldest", () => {
    const book = new LogBook(2);
    book.addLive([line("10:00:01", "a"), line("10:00:02", "b"), line("10:00:03", "c")]);
    expect(book.select(ALL, 10).map((e) => e.text)).toEqual(["c", "b"]);
  });
});
