import { describe, expect, it } from "vitest";
import { HEADING_STEP_DEG, type MarkerStyle, MarkerSprites, headingStep } from "./markerSprites";

/** What the sprites asked of the canvases they made and of the frame they drew into. */
interface Painted {
  width: number;
  height: number;
  transform: number[];
  at: [number, number];
  headingRad: number;
  style: MarkerStyle;
}

function recorder() {
  const painted: Painted[] = [];
  const copies: Array<{ sprite: unknown; x: number; y: number }> = [];
  const createCanvas = (width: number, height: number) => {
    const canvas = { width, height, painted: null as Painted | null };
    const context = {
      setTransform: (...m: number[]) => {
        canvas.painted = { width, height, transform: m, at: [0, 0], headingRad: Number.NaN, style: null! };
      },
    } as unknown as CanvasRenderingContext2D;
    (context as unknown as { canvas: unknown }).canvas = canvas;
    return { canvas: canvas as unknown as CanvasImageSource, context };
  };
  const paint = (context: CanvasRenderingContext2D, x: number, y: number, headingRad: number, style: MarkerStyle) => {
    const canvas = (context as unknown as { canvas: { painted: Painted } }).canvas;
    canvas.painted.at = [x, y];
    canvas.painted.headingRad = headingRad;
    canvas.painted.style = style;
    painted.push(canvas.painted);
  };
  const frame = {
    drawImage: (sprite: unknown, x: number, y: number) => copies.push({ sprite, x, y }),
  } as unknown as CanvasRenderingContext2D;
  return { painted, copies, frame, sprites: new MarkerSprites(paint, 12, createCanvas) };
}

const READY: MarkerStyle = { fill: "#0a0", stroke: "#111", lineWidth: 1.5, scale: 1 };
const SELECTED: MarkerStyle = { ...READY, scale: 1.35 };

describe("headingStep", () => {
  it("rounds to the nearest step and wraps any number of degrees into one turn", () => {
    expect(headingStep(0)).toBe(0);
    expect(headingStep(0.9)).toBe(0);
    expect(headingStep(1.1)).toBe(1);
    expect(headingStep(90)).toBe(90 / HEADING_STEP_DEG);
    expect(headingStep(359.5)).toBe(0); // 360 is north again
    expect(headingStep(-90)).toBe(270 / HEADING_STEP_DEG);
    expect(headingStep(720 + 45)).toBe(Math.round(45 / HEADING_STEP_DEG));
  });
});

describe("MarkerSprites", () => {
  it("paints each look at each heading step once, centred, with the step's heading", () => {
    const { painted, sprites, frame, copies } = recorder();
    sprites.draw(frame, 100, 50, 90.4, READY, 1);
    sprites.draw(frame, 300, 60, 89.6, READY, 1); // the same step
    expect(painted).toHaveLength(1);
    expect(copies[0]!.sprite).toBe(copies[1]!.sprite);
    const [p] = painted;
    const half = Math.ceil(12 + 1.5 / 2 + 1); // 14
    expect([p!.width, p!.height]).toEqual([2 * half, 2 * half]);
    expect(p!.at).toEqual([half, half]);
    expect(p!.headingRad).toBeCloseTo(Math.PI / 2, 10);
    // Copied so that the sprite's centre lands on the drone's pixel.
    expect(copies.map(({ x, y }) => [x, y])).toEqual([
      [100 - half, 50 - half],
      [300 - half, 60 - half],
    ]);
    sprites.draw(frame, 0, 0, 180, READY, 1);
    sprites.draw(frame, 0, 0, 180, SELECTED, 1);
    expect(painted.map((x) => x.style)).toEqual([READY, READY, SELECTED]);
    expect(painted[2]!.width).toBeGreaterThan(painted[0]!.width); // room for the larger marker
    expect(sprites.size).toBe(3);
  });

  it("paints in device pixels and starts again when the pixel ratio changes", () => {
    const { painted, sprites, frame, copies } = recorder();
    sprites.draw(frame, 10.2, 20.7, 0, READY, 1);
    sprites.draw(frame, 10.2, 20.7, 0, READY, 2);
    expect(painted).toHaveLength(2);
    expect(painted[1]!.transform).toEqual([2, 0, 0, 2, 0, 0]);
    const half2 = Math.ceil((12 + 1.5 / 2 + 1) * 2); // 28 device pixels
    expect(painted[1]!.width).toBe(2 * half2);
    expect(painted[1]!.at).toEqual([half2 / 2, half2 / 2]); // CSS pixels under the transform
    expect(copies[1]).toMatchObject({ x: Math.round(10.2 * 2) - half2, y: Math.round(20.7 * 2) - half2 });
    expect(sprites.size).toBe(1); // the ratio-1 sprite was dropped
  });
});
