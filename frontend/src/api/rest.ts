/**
 * The one client of the REST API (docs/api.md) for every page: same-origin requests with the
 * session cookie and the CSRF token, JSON in and out, and every non-2xx answer raised as an
 * ApiError carrying the server's code and detail.
 */
import type { CommandBody, LogLevel } from "../generated/protocol";
import { ApiError, type ErrorBody, NetworkError } from "./errors";
import type { CommandAccepted, DroneDocument } from "./types";

export interface RestOptions {
  /** Root of the API, ending with a slash ("/api/"). */
  base: string;
  csrfToken: string;
  fetch?: typeof fetch;
}

export interface CommandOptions {
  /** Wait for the command's first ("start") or last ("end") status before answering. */
  wait?: "start" | "end";
  timeoutS?: number;
}

export interface LogQuery {
  droneId?: string[];
  loglevel?: LogLevel[];
  /** Only the last N matching lines. */
  limit?: number;
}

type Query = Array<[string, string]>;

export class RestClient {
  private readonly base: string;
  private readonly csrfToken: string;
  private readonly fetchImpl: typeof fetch;

  constructor(options: RestOptions) {
    this.base = options.base;
    this.csrfToken = options.csrfToken;
    this.fetchImpl = options.fetch ?? ((input, init) => fetch(input, init));
  }

  drones(): Promise<DroneDocument[]> {
    return this.json("GET", "drones");
  }

  drone(id: string): Promise<DroneDocument> {
    return this.json("GET", `drones/${encodeURIComponent(id)}`);
  }

  command(id: string, body: CommandBody, options: CommandOptions = {}): Promise<CommandAccepted> {
    const query: Query = [];
    if (options.wait !== undefined) {
      query.push(["wait", options.wait]);
      if (options.timeoutS !== undefined) query.push(["timeout", String(options.timeoutS)]);
    }
    return this.json("POST", `drones/${encodeURIComponent(id)}/cmd`, query, body);
  }

  /** GET /api/drones/logs: the event log as text lines, oldest first. */
  async logLines(query: LogQuery = {}): Promise<string[]> {
    const params: Query = [];
    for (const id of query.droneId ?? []) params.push(["droneId", id]);
    for (const level of query.loglevel ?? []) params.push(["loglevel", level]);
    if (query.limit !== undefined) params.push(["limit", String(query.limit)]);
    const response = await this.send("GET", "drones/logs", params, undefined, "text/plain");
    const text = await response.text();
    if (!response.ok) {
      // The log endpoint answers errors as text: "code: detail".
      const [code, ...rest] = text.split(": ");
      throw new ApiError(response.status, { code, detail: rest.join(": ") || text });
    }
    return text.split("\n").filter((line) => line.length > 0);
  }

  private async json<T>(method: string, path: string, query: Query = [], body?: unknown): Promise<T> {
    const response = await this.send(method, path, query, body, "application/json");
    const text = await response.text();
    let parsed: unknown = null;
    if (text.length > 0) {
      try {
        parsed = JSON.parse(text);
      } catch {
        throw new ApiError(response.status, { code: "not_json", detail: `unexpected answer: ${text.slice(0, 200)}` });
      }
    }
    if (!response.ok) {
      const retry = Number.parseFloat(response.headers.get("Retry-After") ?? "");
      throw new ApiError(response.status, (parsed ?? {}) as ErrorBody, Number.isFinite(retry) ? retry : null);
    }
    return parsed as T;
  }

  private async send(method: string, path: string, query: Query, body: unknown, accept: string): Promise<Response> {
    const search = query.length > 0 ? `?${new URLSearchParams(query).toString()}` : "";
    const headers: Record<string, string> = { Accept: accept };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    if (method !== "GET") headers["X-CSRFToken"] = this.csrfToken;
    try {
      return await this.fetchImpl(`${this.base}${path}${search}`, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
        credentials: "same-origin",
      });
    } catch (error) {
      throw new NetworkError(error);
    }
  }
}
