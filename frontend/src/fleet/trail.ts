/**
 * The recent track of one drone: a fixed-size ring of samples (time, position, altitude above
 * home, speed) for the map's trail and the panel's charts. A sample is kept when the drone moved
 * at least `minStepM` or `maxGapMs` passed since the last one, so a hovering drone costs one
 * sample every few seconds instead of five a second; samples older than the window are dropped.
 * The ring starts small and doubles as samples come, up to `capacity`: a thousand drones that have
 * just appeared cost a few kilobytes each, not the 60 KB of a full ring (allocated, and zeroed, on
 * the snapshot that brought them, while the operator waits for the map).
 */
import { distanceM } from "../geo";

export interface TrailOptions {
  windowMs: number;
  capacity?: number;
  minStepM?: number;
  maxGapMs?: number;
}

/** Samples a new ring holds before it first grows. */
const FIRST_SIZE = 16;

export class Trail {
  // Replaced when the ring grows: read them by index() after the last add().
  times: Float64Array;
  lats: Float64Array;
  lons: Float64Array;
  alts: Float64Array;
  speeds: Float64Array;
  /** The most samples kept. */
  readonly capacity: number;
  private start = 0;
  private count = 0;
  private readonly windowMs: number;
  private readonly minStepM: number;
  private readonly maxGapMs: number;

  constructor(options: TrailOptions) {
    this.capacity = options.capacity ?? 1500;
    const size = Math.min(FIRST_SIZE, this.capacity);
    this.times = new Float64Array(size);
    this.lats = new Float64Array(size);
    this.lons = new Float64Array(size);
    this.alts = new Float64Array(size);
    this.speeds = new Float64Array(size);
    this.windowMs = options.windowMs;
    this.minStepM = options.minStepM ?? 0.5;
    this.maxGapMs = options.maxGapMs ?? 2000;
  }

  get length(): number {
    return this.count;
  }

  /** Index into the arrays of the i-th sample, oldest first. */
  index(i: number): number {
    return (this.start + i) % this.times.length;
  }

  /** Record a sample; returns whether it was kept. */
  add(timeMs: number, lat: number, lon: number, alt: number, speed: number): boolean {
    this.expire(timeMs);
    if (this.count > 0) {
      const last = this.index(this.count - 1);
      if (timeMs < this.times[last]!) return false;
      const moved = distanceM({ lat: this.lats[last]!, lon: this.lons[last]! }, { lat, lon });
      if (moved < this.minStepM && timeMs - this.times[last]! < this.maxGapMs) return false;
    }
    if (this.count === this.times.length && this.count < this.capacity) this.grow();
    let slot: number;
    if (this.count < this.times.length) {
      slot = this.index(this.count);
      this.count += 1;
    } else {
      slot = this.start;
      this.start = (this.start + 1) % this.times.length;
    }
    this.times[slot] = timeMs;
    this.lats[slot] = lat;
    this.lons[slot] = lon;
    this.alts[slot] = alt;
    this.speeds[slot] = speed;
    return true;
  }

  /** Drop the samples older than the window before `nowMs`. */
  expire(nowMs: number): void {
    while (this.count > 0 && nowMs - this.times[this.start]! > this.windowMs) {
      this.start = (this.start + 1) % this.times.length;
      this.count -= 1;
    }
  }

  /** Twice the room (at most `capacity`), the samples copied oldest first to the start. */
  private grow(): void {
    const { start, count } = this;
    const length = this.times.length;
    const size = Math.min(this.capacity, length * 2);
    const copy = (old: Float64Array): Float64Array => {
      const next = new Float64Array(size);
      for (let i = 0; i < count; i += 1) next[i] = old[(start + i) % length]!;
      return next;
    };
    this.times = copy(this.times);
    this.lats = copy(this.lats);
    this.lons = copy(this.lons);
    this.alts = copy(this.alts);
    this.speeds = copy(this.speeds);
    this.start = 0;
  }

  clear(): void {
    this.start = 0;
    this.count = 0;
  }
}
