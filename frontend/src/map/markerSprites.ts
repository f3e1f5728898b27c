/**
 * Drone markers drawn once and copied: each look (fill, outline, size) at each heading step is
 * painted on a small canvas the first time it is needed, and every frame copies it to the drone's
 * pixel. Chromium rasterizes a canvas's paths when the frame is committed, not when the script
 * draws them: filling and stroking a thousand arrows with round joins took ~70 ms a frame in
 * software (the fleet page at 1,000 drones ran at 11 fps, most of each frame in that commit),
 * against ~11 ms for a thousand copies of small canvases (docs/performance.md).
 *
 * The price is a heading shown to the nearest `HEADING_STEP_DEG` (at the arrow's 12 px tip, under
 * half a pixel) and markers placed on whole device pixels.
 */

/** Degrees between two pre-drawn headings. */
export const HEADING_STEP_DEG = 2;
const STEPS = 360 / HEADING_STEP_DEG;

/** How one marker looks: its colours, outline width and size. */
export interface MarkerStyle {
  fill: string;
  stroke: string;
  lineWidth: number;
  /** 1 for a drone's marker; larger for the selected one. */
  scale: number;
}

/** Paints the marker centred on (x, y), pointing to `headingRad` (clockwise from north). */
export type MarkerPainter = (
  context: CanvasRenderingContext2D,
  x: number,
  y: number,
  headingRad: number,
  style: MarkerStyle,
) => void;

/** A canvas of a size with its 2D context (a function, so that tests need no DOM). */
export type CanvasFactory = (width: number, height: number) => {
  canvas: CanvasImageSource;
  context: CanvasRenderingContext2D;
};

/** The heading step (0 .. 179) that shows `headingDeg`, any real number of degrees. */
export function headingStep(headingDeg: number): number {
  const step = Math.round(headingDeg / HEADING_STEP_DEG) % STEPS;
  return step < 0 ? step + STEPS : step;
}

/** The sprites of each look, by heading step; looks are told apart by identity (make each
 * `MarkerStyle` once), which keeps a frame of a thousand markers free of string keys. */
export class MarkerSprites {
  private readonly sprites = new Map<MarkerStyle, Array<CanvasImageSource | undefined>>();
  private ratio = 1;
  private count = 0;

  /** `radius`: how far from its centre the marker reaches at scale 1, outline excluded (CSS px). */
  constructor(
    private readonly paint: MarkerPainter,
    private readonly radius: number,
    private readonly createCanvas: CanvasFactory,
  ) {}

  /** Half the side of a sprite of `style`, device pixels: the marker with its outline and a
   * pixel for antialiasing. */
  half(style: MarkerStyle, ratio: number): number {
    return Math.ceil((this.radius * style.scale + style.lineWidth / 2 + 1) * ratio);
  }

  /** The sprite of `style` at the heading step of `headingDeg` for a device pixel ratio (a new
   * ratio, from a move to another screen, drops the sprites drawn for the old one). */
  get(style: MarkerStyle, headingDeg: number, ratio: number): CanvasImageSource {
    if (ratio !== this.ratio) {
      this.sprites.clear();
      this.count = 0;
      this.ratio = ratio;
    }
    const step = headingStep(headingDeg);
    let byStep = this.sprites.get(style);
    if (byStep === undefined) {
      byStep = new Array<CanvasImageSource | undefined>(STEPS);
      this.sprites.set(style, byStep);
    }
    let sprite = byStep[step];
    if (sprite === undefined) {
      const half = this.half(style, ratio);
      const { canvas, context } = this.createCanvas(2 * half, 2 * half);
      context.setTransform(ratio, 0, 0, ratio, 0, 0);
      this.paint(context, half / ratio, half / ratio, step * HEADING_STEP_DEG * (Math.PI / 180), style);
      sprite = canvas;
      byStep[step] = sprite;
      this.count += 1;
    }
    return sprite;
  }

  /** Copies the marker to `context` centred on the device pixel nearest to (x, y), given in CSS
   * pixels; `context` must have no transform (it is drawn in device pixels). */
  draw(
    context: CanvasRenderingContext2D,
    x: number,
    y: number,
    headingDeg: number,
    style: MarkerStyle,
    ratio: number,
  ): void {
    const sprite = this.get(style, headingDeg, ratio);
    const half = this.half(style, ratio);
    context.drawImage(sprite, Math.round(x * ratio) - half, Math.round(y * ratio) - half);
  }

  /** Sprites painted and kept. */
  get size(): number {
    return this.count;
  }
}
