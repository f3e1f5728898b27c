import { describe, expect, it } from "vitest";
import { Backoff } from "./backoff";
import { LiveClient, type LinkStatus, preopened, type SocketLike, type Timers } from "./live";

class FakeSocket implements SocketLike {
  onopen: ((event: Event) => void) | null = null;
  onmessage: ((event: MessageEvent) => void) | null = null;
  onclose: ((event: CloseEvent) => void) | null = null;
  onerror: ((event: Event) => void) | null = null;
  closedWith: number | null = null;

  receive(frame: unknown): void {
    this.onmessage?.({ data: JSON.stringify(frame) } as MessageEvent);
  }

  drop(code: number): void {
    this.onclose?.({ code } as CloseEvent);
  }

  close(code?: number): void {
    this.closedWith = code ?? 1000;
  }
}

class FakeTimers implements Timers {
  pending: Array<{ handle: number; ms: number; callback: () => void }> = [];
  private next = 1;

  setTimeout(callback: () => void, ms: number): number {
    const handle = this.next++;
    this.pending.push({ handle, ms, callback });
    return handle;
  }

  clearTimeout(handle: number): void {
    this.pending = this.pending.filter((t) => t.handle !== handle);
  }

  fire(): number {
    const timer = this.pending.shift()!;
    timer.callback();
    return timer.ms;
  }
}

const WHOLE_SNAPSHOT = { type: "snapshot", part: 1, parts: 1, drones: {} };

function setUp() {
  const sockets: FakeSocket[] = [];
  const timers = new FakeTimers();
  const seen: { statuses: LinkStatus[]; snapshots: number; telemetry: number; unauthenticated: number } = {
    statuses: [],
    snapshots: 0,
    telemetry: 0,
    unauthenticated: 0,
  };
  const client = new LiveClient(
    "ws://ground/ws/fleet",
    {
      snapshot: () => (seen.snapshots += 1),
      telemetry: () => (seen.telemetry += 1),
      events: () => undefined,
      status: (s) => seen.statuses.push(s),
      unauthenticated: () => (seen.unauthenticated += 1),
    },
    {
      socket: () => {
        const socket = new FakeSocket();
        sockets.push(socket);
        return socket;
      },
      backoff: new Backoff(500, 8000, 0),
      timers,
    },
  );
  return { client, sockets, timers, seen };
}

describe("LiveClient", () => {
  it("is live once the first snapshot arrives, not when the socket opens", () => {
    const { client, sockets, seen } = setUp();
    client.start();
    expect(client.status.state).toBe("connecting");
    sockets[0]!.receive(WHOLE_SNAPSHOT);
    expect(client.status.state).toBe("live");
    expect(seen.snapshots).toBe(1);
  });

  it("reconnects after a drop with growing delays, and starts over after a snapshot", () => {
    const { client, sockets, timers, seen } = setUp();
    client.start();
    sockets[0]!.receive(WHOLE_SNAPSHOT);
    sockets[0]!.drop(1006);
    expect(client.status).toMatchObject({ state: "reconnecting", retryInMs: 500 });
    expect(timers.fire()).toBe(500);
    sockets[1]!.drop(1006);
    expect(timers.fire()).toBe(1000);
    sockets[2]!.drop(1006);
    expect(timers.fire()).toBe(2000);
    // The new connection's snapshot replaces what the page knew and resets the back-off.
    sockets[3]!.receive(WHOLE_SNAPSHOT);
    expect(seen.snapshots).toBe(2);
    expect(client.status.state).toBe("live");
    sockets[3]!.drop(4011);
    expect(client.status).toMatchObject({ state: "reconnecting", retryInMs: 500 });
    expect(client.status.detail).toContain("Redis");
  });

  it("is live only once every part of the snapshot arrived, and says when a frame came between them", () => {
    const { client, sockets, seen } = setUp();
    client.start();
    sockets[0]!.receive({ type: "snapshot", part: 1, parts: 2, drones: { d1: { record: null, telemetry: null } } });
    expect(seen.snapshots).toBe(0);
    expect(client.status.state).toBe("connecting");
    sockets[0]!.receive({ type: "telemetry", drones: {} });
    expect(client.badFrameCount).toBe(1);
    sockets[0]!.receive({ type: "snapshot", part: 2, parts: 2, drones: { d2: { record: null, telemetry: null } } });
    expect(seen.snapshots).toBe(1);
    expect(client.status.state).toBe("live");
  });

  it("drops the parts of a snapshot that the closed socket did not finish", () => {
    const { client, sockets, timers, seen } = setUp();
    client.start();
    sockets[0]!.receive({ type: "snapshot", part: 1, parts: 2, drones: {} });
    sockets[0]!.drop(1006);
    timers.fire();
    sockets[1]!.receive({ type: "snapshot", part: 2, parts: 2, drones: {} });
    expect(seen.snapshots).toBe(0);
    expect(client.badFrameCount).toBe(1);
  });

  it("stops for good and says so when the session is gone", () => {
    const { client, sockets, timers, seen } = setUp();
    client.start();
    sockets[0]!.drop(4401);
    expect(client.status.state).toBe("closed");
    expect(seen.unauthenticated).toBe(1);
    expect(timers.pending).toHaveLength(0);
  });

  it("shows the ground's lost live feed until the snapshot that follows its return", () => {
    const { client, sockets } = setUp();
    client.start();
    sockets[0]!.receive(WHOLE_SNAPSHOT);
    sockets[0]!.receive({ type: "live", ok: false, detail: "Redis subscription lost" });
    expect(client.status).toMatchObject({ state: "degraded", detail: "Redis subscription lost" });
    sockets[0]!.receive({ type: "live", ok: true });
    expect(client.status.state).toBe("degraded");
    sockets[0]!.receive(WHOLE_SNAPSHOT);
    expect(client.status.state).toBe("live");
  });

  it("counts a frame it cannot read and goes on with the next", () => {
    const { client, sockets, seen } = setUp();
    client.start();
    sockets[0]!.onmessage?.({ data: "garbage" } as MessageEvent);
    sockets[0]!.receive({ type: "telemetry", drones: {} });
    expect(client.badFrameCount).toBe(1);
    expect(seen.telemetry).toBe(1);
  });

  it("ignores the old socket's close after stop()", () => {
    const { client, sockets, timers } = setUp();
    client.start();
    client.stop();
    expect(sockets[0]!.closedWith).toBe(1000);
    sockets[0]!.drop(1006);
    expect(timers.pending).toHaveLength(0);
    expect(client.status.state).toBe("closed");
  });
});

describe("preopened", () => {
  const URL = "ws://ground/ws/fleet";

  it("opens at once, hands that socket to the client's first connection, and opens anew after", () => {
    const opened: FakeSocket[] = [];
    const open = () => {
      const socket = new FakeSocket();
      opened.push(socket);
      return socket;
    };
    const factory = preopened(URL, open);
    expect(opened).toHaveLength(1); // before any client exists
    const seen: number[] = [];
    const timers = new FakeTimers();
    const client = new LiveClient(
      URL,
      { snapshot: () => seen.push(1), telemetry: () => undefined, events: () => undefined, status: () => undefined },
      { socket: factory, backoff: new Backoff(500, 8000, 0), timers },
    );
    client.start();
    expect(opened).toHaveLength(1);
    opened[0]!.receive(WHOLE_SNAPSHOT); // the early socket's frames reach the client
    expect(seen).toEqual([1]);
    opened[0]!.drop(1006);
    timers.fire();
    expect(opened).toHaveLength(2); // a reconnection gets a socket of its own
    opened[1]!.receive(WHOLE_SNAPSHOT);
    expect(seen).toEqual([1, 1]);
    expect(client.status.state).toBe("live");
  });

  it("leaves a failure to open to the client, which reports it and retries", () => {
    let attempts = 0;
    const factory = preopened(URL, () => {
      attempts += 1;
      throw new SyntaxError("bad url");
    });
    const statuses: LinkStatus[] = [];
    const client = new LiveClient(
      URL,
      { snapshot: () => undefined, telemetry: () => undefined, events: () => undefined, status: (s) => statuses.push(s) },
      { socket: factory, backoff: new Backoff(500, 8000, 0), timers: new FakeTimers() },
    );
    client.start();
    expect(attempts).toBe(2);
    expect(statuses.at(-1)?.state).toBe("reconnecting");
    expect(statuses.at(-1)?.detail).toContain("bad url");
  });
});
