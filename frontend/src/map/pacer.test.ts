import { describe, expect, it } from "vitest";
import { type FrameHost, RedrawPacer } from "./pacer";

/** A clock, animation frames and timers moved by hand. */
class ManualHost implements FrameHost {
  time = 0;
  frames = new Map<number, () => void>();
  timers = new Map<number, { at: number; callback: () => void }>();
  private next = 1;

  now(): number {
    return this.time;
  }
  requestFrame(callback: () => void): number {
    this.frames.set(this.next, callback);
    return this.next++;
  }
  cancelFrame(handle: number): void {
    this.frames.delete(handle);
  }
  setTimeout(callback: () => void, ms: number): number {
    this.timers.set(this.next, { at: this.time + ms, callback });
    return this.next++;
  }
  clearTimeout(handle: number): void {
    this.timers.delete(handle);
  }
  /** Move the clock by `ms`, firing the timers due, then run one animation frame. */
  frame(ms = 16): void {
    this.time += ms;
    for (const [handle, timer] of [...this.timers]) {
      if (timer.at <= this.time) {
        this.timers.delete(handle);
        timer.callback();
      }
    }
    const due = [...this.frames.values()];
    this.frames.clear();
    for (const callback of due) callback();
  }
}

function setUp(minGapMs = 40) {
  const host = new ManualHost();
  const draws: number[] = [];
  const pacer = new RedrawPacer(() => draws.push(host.time), minGapMs, host);
  return { host, draws, pacer };
}

describe("RedrawPacer", () => {
  it("draws once per frame however many changes come", () => {
    const { host, draws, pacer } = setUp();
    for (let i = 0; i < 50; i += 1) pacer.dataChange();
    pacer.nextFrame();
    host.frame();
    expect(draws).toEqual([16]);
  });

  it("draws data changes at most every minGapMs, and the last change always", () => {
    const { host, draws, pacer } = setUp(40);
    for (let t = 0; t < 200; t += 16) {
      pacer.dataChange(); // a telemetry frame before every animation frame
      host.frame();
    }
    const gaps = draws.slice(1).map((t, i) => t - draws[i]!);
    expect(draws.length).toBeGreaterThanOrEqual(4);
    expect(Math.min(...gaps)).toBeGreaterThanOrEqual(40);
    // A change right after a redraw waits for the gap, then is drawn; then nothing without one.
    host.frame(100);
    const count = draws.length;
    pacer.dataChange();
    host.frame();
    expect(draws.length).toBe(count + 1);
    pacer.dataChange();
    host.frame();
    expect(draws.length).toBe(count + 1);
    host.frame(30);
    host.frame();
    expect(draws.length).toBe(count + 2);
    host.frame(100);
    expect(draws.length).toBe(count + 2);
  });

  it("draws a change of the view in the next frame, even right after a redraw", () => {
    const { host, draws, pacer } = setUp(40);
    pacer.dataChange();
    host.frame();
    pacer.nextFrame();
    host.frame();
    expect(draws).toEqual([16, 32]);
  });

  it("draws nothing once cancelled", () => {
    const { host, draws, pacer } = setUp(40);
    pacer.dataChange();
    host.frame();
    pacer.dataChange();
    pacer.cancel();
    host.frame(100);
    host.frame(100);
    expect(draws).toEqual([16]);
  });
});
