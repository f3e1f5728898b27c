import { describe, expect, it } from "vitest";
import { Backoff } from "./backoff";

describe("Backoff", () => {
  it("doubles the delay from the first one up to the maximum", () => {
    const backoff = new Backoff(500, 4000, 0);
    expect([1, 2, 3, 4, 5].map(() => backoff.next())).toEqual([500, 1000, 2000, 4000, 4000]);
  });

  it("starts again from the first delay after a reset", () => {
    const backoff = new Backoff(500, 4000, 0);
    backoff.next();
    backoff.next();
    backoff.reset();
    expect(backoff.next()).toBe(500);
  });

  it("spreads the delays by the jitter around the base delay", () => {
    expect(new Backoff(1000, 10_000, 0.2, () => 0).next()).toBe(800);
    expect(new Backoff(1000, 10_000, 0.2, () => 1).next()).toBe(1200);
  });
});
