/**
 * The fleet log: the event log's history (GET /api/drones/logs, text lines) merged with the live
 * `LogLine` events, newest first, deduplicated (the history may end with lines the websocket
 * also delivered), bounded in size. Times are shown in the server's time zone, as the history
 * lines are written, so both kinds read the same.
 */
import type { CommandSource, LogLevel, LogLineEvent } from "../generated/protocol";

export interface LogEntry {
  /** "2021-01-24 17:04:15,369" in the server's time zone. */
  time: string;
  level: LogLevel;
  /** The drone's id, or "ground" for the ground station's own lines. */
  drone: string;
  text: string;
  /** Who caused the line ("user olga", "mission m12"), when known. */
  sender: string | null;
}

const LINE = /^(\d{4}-\d{2}-\d{2} \d{2}:\d{2}:\d{2},\d{3}) (INFO|WARN|ERROR) (\S+) - (.*)$/;
const SENDER = /\(by ((?:user|token|mission|ground) [^)]+)\)$/;
export const GROUND_NAME = "ground";

/** One line of GET /api/drones/logs, or null when it is not in the log's format. */
export function parseLogLine(line: string): LogEntry | null {
  const match = LINE.exec(line);
  if (match === null) return null;
  const [, time, level, drone, text] = match as unknown as [string, string, string, string, string];
  return { time, level: level.toLowerCase() as LogLevel, drone, text, sender: SENDER.exec(text)?.[1] ?? null };
}

export function senderText(source: CommandSource | null): string | null {
  return source === null ? null : `${source.kind} ${source.name}`;
}

/** Formats epoch milliseconds as the log does, in a given IANA time zone. */
export class LogClock {
  private readonly format: Intl.DateTimeFormat;

  constructor(timeZone: string) {
    this.format = new Intl.DateTimeFormat("en-CA", {
      timeZone,
      year: "numeric",
      month: "2-digit",
      day: "2-digit",
      hour: "2-digit",
      minute: "2-digit",
      second: "2-digit",
      hourCycle: "h23",
    });
  }

  text(atMs: number): string {
    const parts: Record<string, string> = {};
    for (const part of this.format.formatToParts(new Date(atMs))) parts[part.type] = part.value;
    const ms = String(((atMs % 1000) + 1000) % 1000).padStart(3, "0");
    return `${parts.year}-${parts.month}-${parts.day} ${parts.hour}:${parts.minute}:${parts.second},${ms}`;
  }
}

export function entryOfEvent(event: LogLineEvent, clock: LogClock): LogEntry {
  return {
    time: clock.text(event.at_ms),
    level: event.level,
    drone: event.drone_id === "" ? GROUND_NAME : event.drone_id,
    text: event.text,
    sender: senderText(event.source) ?? SENDER.exec(event.text)?.[1] ?? null,
  };
}

export interface LogFilter {
  levels: ReadonlySet<LogLevel>;
  /** Empty: every drone. */
  drones: ReadonlySet<string>;
}

export class LogBook {
  /** Newest first. */
  private entries: LogEntry[] = [];
  private readonly keys = new Set<string>();
  version = 0;

  constructor(private readonly capacity = 2000) {}

  get size(): number {
    return this.entries.length;
  }

  /** Add live entries (in the order they happened). */
  addLive(entries: LogEntry[]): void {
    for (const entry of entries) {
      if (!this.remember(entry)) continue;
      this.entries.unshift(entry);
    }
    this.trim();
  }

  /** Add the history (oldest first, as the API returns it): it goes below what is already here. */
  addHistory(entries: LogEntry[]): void {
    const older: LogEntry[] = [];
    for (const entry of entries) {
      if (this.remember(entry)) older.push(entry);
    }
    older.reverse();
    // The live entries are newer than any history line, but keep the order by time in any case.
    this.entries = [...this.entries, ...older].sort((a, b) => (a.time < b.time ? 1 : a.time > b.time ? -1 : 0));
    this.trim();
  }

  /** The newest `limit` entries that pass the filter. */
  select(filter: LogFilter, limit: number): LogEntry[] {
    const out: LogEntry[] = [];
    for (const entry of this.entries) {
      if (!filter.levels.has(entry.level)) continue;
      if (filter.drones.size > 0 && !filter.drones.has(entry.drone)) continue;
      out.push(entry);
      if (out.length >= limit) break;
    }
    return out;
  }

  private remember(entry: LogEntry): boolean {
    const key = `${entry.time}|${entry.drone}|${entry.text}`;
    if (this.keys.has(key)) return false;
    this.keys.add(key);
    this.version += 1;
    return true;
  }

  private trim(): void {
    while (this.entries.length > this.capacity) {
      const dropped = this.entries.pop()!;
      this.keys.delete(`${dropped.time}|${dropped.drone}|${dropped.text}`);
    }
  }
}
