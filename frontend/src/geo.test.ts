import { describe, expect, it } from "vitest";
import { bearingDeg, distanceM, formatLatLon, isValidLatLon } from "./geo";
import { decimalsFor, gridStep } from "./map/gridStep";

describe("geo", () => {
  it("measures a degree of latitude as about 111 km", () => {
    expect(distanceM({ lat: 40, lon: -8 }, { lat: 41, lon: -8 })).toBeCloseTo(111_195, -1);
  });

  it("gives bearings clockwise from North", () => {
    expect(bearingDeg({ lat: 40, lon: -8 }, { lat: 40, lon: -7.9 })).toBeCloseTo(90, 0);
    expect(bearingDeg({ lat: 40, lon: -8 }, { lat: 39.9, lon: -8 })).toBeCloseTo(180, 5);
  });

  it("refuses coordinates out of range and NaN", () => {
    expect(isValidLatLon(91, 0)).toBe(false);
    expect(isValidLatLon(0, Number.NaN)).toBe(false);
    expect(isValidLatLon(-90, 180)).toBe(true);
  });

  it("writes six decimals", () => {
    expect(formatLatLon({ lat: 40.6334901, lon: -8.6608147 })).toBe("40.633490, -8.660815");
  });
});

describe("gridStep", () => {
  it("keeps the grid lines at least 110 px apart and labels them with enough decimals", () => {
    for (let zoom = 2; zoom <= 21; zoom += 1) {
      const step = gridStep(zoom);
      expect((step * 256 * 2 ** zoom) / 360).toBeGreaterThanOrEqual(110);
    }
    expect(gridStep(18)).toBe(0.001);
    expect(decimalsFor(0.0005)).toBe(4);
    expect(decimalsFor(10)).toBe(0);
  });
});
