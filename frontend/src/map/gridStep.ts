/** Grid spacing for the coordinate grid (map/grid.ts), apart from Leaflet so it can be tested alone. */

const STEPS = [
  90, 45, 20, 10, 5, 2, 1, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002, 0.0001, 0.00005, 0.00002,
  0.00001,
];
const MIN_SPACING_PX = 110;

/** The grid step in degrees for a zoom level: the finest with lines at least MIN_SPACING_PX apart. */
export function gridStep(zoom: number): number {
  const pxPerDegree = (256 * 2 ** zoom) / 360;
  let chosen = STEPS[0]!;
  for (const step of STEPS) {
    if (step * pxPerDegree >= MIN_SPACING_PX) chosen = step;
  }
  return chosen;
}

export function decimalsFor(step: number): number {
  return Math.max(0, Math.ceil(-Math.log10(step) - 1e-9));
}
