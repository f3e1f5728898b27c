import { describe, expect, it } from "vitest";
import { ApiError, NetworkError } from "./errors";
import { RestClient } from "./rest";

interface Call {
  url: string;
  init: RequestInit;
}

function client(status: number, body: string, headers: Record<string, string> = {}): [RestClient, Call[]] {
  const calls: Call[] = [];
  const fetchImpl = async (url: RequestInfo | URL, init?: RequestInit): Promise<Response> => {
    calls.push({ url: String(url), init: init ?? {} });
    return new Response(body, { status, headers });
  };
  return [new RestClient({ base: "/api/", csrfToken: "tok", fetch: fetchImpl as typeof fetch }), calls];
}

describe("RestClient", () => {
  it("posts a command as JSON with the CSRF token and the wait parameters", async () => {
    const [rest, calls] = client(200, '{"cmdId":"c1"}');
    const answer = await rest.command("drone01", { mode: "action", cmd: "takeoff", alt: 5 }, { wait: "end", timeoutS: 30 });
    expect(answer).toEqual({ cmdId: "c1" });
    expect(calls[0]!.url).toBe("/api/drones/drone01/cmd?wait=end&timeout=30");
    expect(calls[0]!.init.method).toBe("POST");
    expect(calls[0]!.init.body).toBe('{"mode":"action","cmd":"takeoff","alt":5}');
    expect((calls[0]!.init.headers as Record<string, string>)["X-CSRFToken"]).toBe("tok");
  });

  it("raises the server's code and detail on an error answer", async () => {
    const [rest] = client(409, '{"code":"drone_manual_mode","detail":"a pilot flies it","droneId":"d1"}');
    const error = await rest.command("d1", { mode: "action", cmd: "arm" }).catch((e: unknown) => e);
    expect(error).toBeInstanceOf(ApiError);
    expect((error as ApiError).status).toBe(409);
    expect((error as ApiError).code).toBe("drone_manual_mode");
    expect((error as ApiError).detail).toBe("a pilot flies it");
  });

  it("reads Retry-After of a 429", async () => {
    const [rest] = client(429, '{"code":"throttled","detail":"slow down"}', { "Retry-After": "3" });
    const error = (await rest.command("d1", { mode: "action", cmd: "arm" }).catch((e: unknown) => e)) as ApiError;
    expect(error.retryAfterS).toBe(3);
  });

  it("asks the log with repeated filters and splits its lines", async () => {
    const [rest, calls] = client(200, "line one\nline two\n");
    const lines = await rest.logLines({ droneId: ["d1", "d2"], loglevel: ["warn"], limit: 50 });
    expect(lines).toEqual(["line one", "line two"]);
    expect(calls[0]!.url).toBe("/api/drones/logs?droneId=d1&droneId=d2&loglevel=warn&limit=50");
  });

  it("turns the log's text errors into ApiError", async () => {
    const [rest] = client(400, "invalid: loglevel: bad");
    const error = (await rest.logLines({}).catch((e: unknown) => e)) as ApiError;
    expect([error.status, error.code, error.detail]).toEqual([400, "invalid", "loglevel: bad"]);
  });

  it("raises NetworkError when no answer comes", async () => {
    const rest = new RestClient({
      base: "/api/",
      csrfToken: "t",
      fetch: (async () => {
        throw new TypeError("Failed to fetch");
      }) as typeof fetch,
    });
    await expect(rest.drones()).rejects.toBeInstanceOf(NetworkError);
  });
});
