import { describe, expect, it } from "vitest";
import { Trail } from "./trail";

const LAT = 40.6335;
const LON = -8.6608;
const METRE_LAT = 1 / 111_195; // degrees of latitude per metre on the sphere

describe("Trail", () => {
  it("keeps a hovering drone's samples only every maxGapMs", () => {
    const trail = new Trail({ windowMs: 60_000, minStepM: 0.5, maxGapMs: 2000 });
    for (let t = 0; t <= 5000; t += 200) trail.add(t, LAT, LON, 5, 0);
    expect(trail.length).toBe(3); // t = 0, 2000, 4000
  });

  it("keeps every sample of a moving drone", () => {
    const trail = new Trail({ windowMs: 60_000, minStepM: 0.5 });
    for (let i = 0; i < 10; i += 1) trail.add(i * 200, LAT + i * METRE_LAT, LON, 5, 5);
    expect(trail.length).toBe(10);
  });

  it("forgets samples older than its window", () => {
    const trail = new Trail({ windowMs: 1000, minStepM: 0 });
    for (let t = 0; t <= 3000; t += 500) trail.add(t, LAT + t * METRE_LAT, LON, 0, 0);
    expect(trail.length).toBe(3);
    expect(trail.times[trail.index(0)]).toBe(2000);
  });

  it("overwrites the oldest sample when full, oldest first by index", () => {
    const trail = new Trail({ windowMs: 1e9, capacity: 3, minStepM: 0 });
    for (let i = 0; i < 5; i += 1) trail.add(i, LAT + i * METRE_LAT, LON, i, 0);
    expect([0, 1, 2].map((i) => trail.alts[trail.index(i)])).toEqual([2, 3, 4]);
  });

  it("starts small and grows to its capacity, keeping the samples in order", () => {
    const trail = new Trail({ windowMs: 1e9, capacity: 100, minStepM: 0 });
    expect(trail.times.length).toBeLessThan(100);
    trail.add(0, LAT, LON, 0, 0);
    trail.expire(1e9 + 1); // the ring's start moves away from index 0 before it grows
    for (let i = 1; i <= 130; i += 1) trail.add(1e9 + i, LAT + i * METRE_LAT, LON, i, 0);
    expect(trail.length).toBe(100);
    expect(trail.times.length).toBe(100);
    const alts = Array.from({ length: trail.length }, (_, i) => trail.alts[trail.index(i)]);
    expect(alts).toEqual(Array.from({ length: 100 }, (_, i) => i + 31));
  });
});
