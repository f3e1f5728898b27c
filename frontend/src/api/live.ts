/**
 * The one websocket client of /ws/fleet. It opens the socket with the page's session, hands each
 * frame to the page, and after any loss reconnects with back-off; every new connection starts
 * with a snapshot, which replaces what the page knew. Its link state says what the operator can
 * trust:
 *
 * - `connecting`: first connection, no snapshot yet;
 * - `live`: a whole snapshot arrived (all its parts: ./snapshot.ts) and frames flow;
 * - `degraded`: the socket is open but the ground lost its Redis subscription (frames missed;
 *   a snapshot follows when it is back);
 * - `reconnecting`: the socket closed; the next attempt is scheduled (`retryInMs`);
 * - `closed`: the server refused us for good (logged out: 4401, no viewer role: 4403), or stop().
 */
import { Backoff } from "./backoff";
import {
  type DroppedFrame,
  type EventsFrame,
  FrameError,
  parseFrame,
  type Snapshot,
  type TelemetryFrame,
} from "./frames";
import { SnapshotAssembler } from "./snapshot";

export type LinkState = "connecting" | "live" | "degraded" | "reconnecting" | "closed";

export interface LinkStatus {
  state: LinkState;
  detail: string;
  /** When reconnecting: in how many ms the next attempt starts. */
  retryInMs?: number;
}

export interface LiveHandlers {
  /** The whole fleet, once every part of a snapshot arrived. */
  snapshot(snapshot: Snapshot): void;
  telemetry(frame: TelemetryFrame): void;
  events(frame: EventsFrame): void;
  dropped?(frame: DroppedFrame): void;
  status(status: LinkStatus): void;
  /** The server closed with 4401: the session is gone. */
  unauthenticated?(): void;
  /** A frame could not be understood (counted and reported, never thrown into the socket). */
  badFrame?(error: FrameError): void;
}

/** The part of the browser's WebSocket this client uses (tests give their own). */
export interface SocketLike {
  onopen: ((event: Event) => void) | null;
  onmessage: ((event: MessageEvent) => void) | null;
  onclose: ((event: CloseEvent) => void) | null;
  onerror: ((event: Event) => void) | null;
  close(code?: number, reason?: string): void;
}

export type SocketFactory = (url: string) => SocketLike;

export interface Timers {
  setTimeout(callback: () => void, ms: number): number;
  clearTimeout(handle: number): void;
}

export const CLOSE_UNAUTHENTICATED = 4401;
export const CLOSE_FORBIDDEN = 4403;
export const CLOSE_TOO_SLOW = 4008;
export const CLOSE_UNAVAILABLE = 4011;

const CLOSE_REASONS: Record<number, string> = {
  [CLOSE_TOO_SLOW]: "the browser fell behind the live stream",
  [CLOSE_UNAVAILABLE]: "the ground station cannot serve its live state (Redis unavailable, or a frame it could not send)",
  1006: "the connection to the ground station was lost",
  1001: "the ground station is restarting",
};

/** The fleet websocket, with the subprotocol the server expects. */
export function openFleetSocket(url: string): SocketLike {
  return new WebSocket(url, ["fleetdeck"]);
}

/**
 * Opens the websocket now and returns a socket factory whose first call hands that socket over;
 * every later call (a reconnection) opens a new one. A page calls this before it builds itself, so
 * that the handshake and the server's read of the snapshot overlap that work, and gives the
 * factory to its LiveClient, started within the same task: a socket's events are dispatched as
 * tasks, so none fires before the client has set its handlers. When opening throws here, the
 * client's first attempt opens again and reports why it fails.
 */
export function preopened(url: string, open: SocketFactory = openFleetSocket): SocketFactory {
  let first: SocketLike | null;
  try {
    first = open(url);
  } catch {
    first = null;
  }
  return (u) => {
    const socket = u === url ? first : null;
    first = null;
    return socket ?? open(u);
  };
}

export interface LiveOptions {
  socket?: SocketFactory;
  backoff?: Backoff;
  timers?: Timers;
}

export class LiveClient {
  private socket: SocketLike | null = null;
  private retry: number | null = null;
  private stopped = false;
  private badFrames = 0;
  private readonly assembler = new SnapshotAssembler();
  private readonly makeSocket: SocketFactory;
  private readonly backoff: Backoff;
  private readonly timers: Timers;
  private current: LinkStatus = { state: "connecting", detail: "connecting to the ground station" };

  constructor(
    private readonly url: string,
    private readonly handlers: LiveHandlers,
    options: LiveOptions = {},
  ) {
    this.makeSocket = options.socket ?? openFleetSocket;
    this.backoff = options.backoff ?? new Backoff();
    this.timers = options.timers ?? {
      setTimeout: (callback, ms) => window.setTimeout(callback, ms),
      clearTimeout: (handle) => window.clearTimeout(handle),
    };
  }

  get status(): LinkStatus {
    return this.current;
  }

  /** Frames that could not be parsed since the page opened. */
  get badFrameCount(): number {
    return this.badFrames;
  }

  start(): void {
    this.stopped = false;
    this.connect();
  }

  stop(): void {
    this.stopped = true;
    if (this.retry !== null) this.timers.clearTimeout(this.retry);
    this.retry = null;
    const socket = this.socket;
    this.socket = null;
    socket?.close(1000, "page closed");
    this.setStatus({ state: "closed", detail: "stopped" });
  }

  /** Close the socket as if the network dropped it (for a manual "reconnect now"). */
  reconnectNow(): void {
    if (this.retry !== null) {
      this.timers.clearTimeout(this.retry);
      this.retry = null;
      this.connect();
      return;
    }
    this.socket?.close(4000, "reconnect requested");
  }

  private connect(): void {
    this.retry = null;
    let socket: SocketLike;
    try {
      socket = this.makeSocket(this.url);
    } catch (error) {
      this.scheduleReconnect(`could not open the websocket (${String(error)})`);
      return;
    }
    this.socket = socket;
    this.assembler.reset();
    socket.onmessage = (event) => {
      if (this.socket === socket) this.receive(String(event.data));
    };
    socket.onclose = (event) => {
      if (this.socket !== socket) return;
      this.socket = null;
      this.closed(event.code);
    };
    // Errors are followed by a close event, which decides what happens next.
    socket.onerror = null;
    socket.onopen = null;
  }

  private receive(text: string): void {
    try {
      this.handle(text);
    } catch (error) {
      if (!(error instanceof FrameError)) throw error;
      this.bad(error);
    }
  }

  private bad(error: FrameError): void {
    this.badFrames += 1;
    this.handlers.badFrame?.(error);
  }

  private handle(text: string): void {
    const frame = parseFrame(text);
    if (frame.type === "snapshot") {
      const whole = this.assembler.add(frame);
      if (whole === null) return;
      this.backoff.reset();
      this.handlers.snapshot(whole);
      this.setStatus({ state: "live", detail: "live" });
      return;
    }
    if (this.assembler.assembling) {
      // The server sends nothing between the parts; said, and the frame still used.
      this.bad(new FrameError(`a ${frame.type} frame came between the parts of a snapshot`));
    }
    switch (frame.type) {
      case "telemetry":
        this.handlers.telemetry(frame);
        break;
      case "events":
        this.handlers.events(frame);
        break;
      case "dropped":
        this.handlers.dropped?.(frame);
        break;
      case "live":
        if (!frame.ok) {
          this.setStatus({ state: "degraded", detail: frame.detail ?? "the ground station lost its live feed" });
        }
        // ok: true is followed by a snapshot, which sets the state back to live.
        break;
    }
  }

  private closed(code: number): void {
    if (this.stopped) return;
    if (code === CLOSE_UNAUTHENTICATED) {
      this.setStatus({ state: "closed", detail: "logged out: log in again" });
      this.handlers.unauthenticated?.();
      return;
    }
    if (code === CLOSE_FORBIDDEN) {
      this.setStatus({ state: "closed", detail: "your account has no viewer role any more" });
      return;
    }
    this.scheduleReconnect(CLOSE_REASONS[code] ?? `the connection closed (code ${code})`);
  }

  private scheduleReconnect(why: string): void {
    const delay = this.backoff.next();
    this.setStatus({ state: "reconnecting", detail: why, retryInMs: delay });
    this.retry = this.timers.setTimeout(() => this.connect(), delay);
  }

  private setStatus(status: LinkStatus): void {
    this.current = status;
    this.handlers.status(status);
  }
}

/** ws(s)://<this host><path>: the socket goes where the page came from. */
export function liveUrl(path: string, location: Location = window.location): string {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${location.host}${path}`;
}
