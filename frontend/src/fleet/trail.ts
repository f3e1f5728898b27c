/**
 * The recent track of one drone: a fixed-size ring of samples (time, position, altitude above
 * home, speed) for the map's trail and the panel's charts. A sample is kept when the drone moved
 * at least `minStepM` or `maxGapMs` passed since the last one, so a hovering drone costs one
 * sample every few seconds instead of five a second; samples older than the window are dropped.
 */
import { distanceM } from "../geo";

export interface TrailOptions {
  windowMs: number;
  capacity?: number;
  minStepM?: number;
  maxGapMs?: number;
}

export class Trail {
  readonly times: Float64Array;
  readonly lats: Float64Array;
  readonly lons: Float64Array;
  readonly alts: Float64Array;
  readonly speeds: Float64Array;
  private start = 0;
  private count = 0;
  private readonly windowMs: number;
  private readonly minStepM: number;
  private readonly maxGapMs: number;

  constructor(options: TrailOptions) {
    const capacity = options.capacity ?? 1500;
    this.times = new Float64Array(capacity);
    this.lats = new Float64Array(capacity);
    this.lons = new Float64Array(capacity);
    this.alts = new Float64Array(capacity);
    this.speeds = new Float64Array(capacity);
    this.windowMs = options.windowMs;
    this.minStepM = options.minStepM ?? 0.5;
    this.maxGapMs = options.maxGapMs ?? 2000;
  }

  get length(): number {
    return this.count;
  }

  get capacity(): number {
    return this.times.length;
  }

  /** Index into the arrays of the i-th sample, oldest first. */
  index(i: number): number {
    return (this.start + i) % this.capacity;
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
    let slot: number;
    if (this.count < this.capacity) {
      slot = this.index(this.count);
      this.count += 1;
    } else {
      slot = this.start;
      this.start = (this.start + 1) % this.capacity;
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
      this.start = (this.start + 1) % this.capacity;
      this.count -= 1;
    }
  }

  clear(): void {
    this.start = 0;
    this.count = 0;
  }
}
