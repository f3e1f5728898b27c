/**
 * When the map's canvas is redrawn. A redraw of the whole fleet costs the page's main thread more
 * than its JavaScript (the software compositor copies the canvas out on every frame that changed
 * it): at 1,000 drones the telemetry frames alone asked for one nearly every animation frame,
 * although each drone moves only five times a second. So a change of the data (telemetry, events,
 * the clock) is drawn in the first animation frame at least `minGapMs` after the last redraw,
 * while a change of the view or of the selection, which the operator is waiting to see, is drawn
 * in the next frame. Never more than one redraw per frame, however many changes.
 */

/** The browser's frame and timer calls (tests give their own). */
export interface FrameHost {
  now(): number;
  requestFrame(callback: () => void): number;
  cancelFrame(handle: number): void;
  setTimeout(callback: () => void, ms: number): number;
  clearTimeout(handle: number): void;
}

export const browserFrames: FrameHost = {
  now: () => performance.now(),
  requestFrame: (callback) => requestAnimationFrame(callback),
  cancelFrame: (handle) => cancelAnimationFrame(handle),
  setTimeout: (callback, ms) => window.setTimeout(callback, ms),
  clearTimeout: (handle) => window.clearTimeout(handle),
};

export class RedrawPacer {
  private frame: number | null = null;
  private timer: number | null = null;
  private dataChanged = false;
  private lastDrawAt = Number.NEGATIVE_INFINITY;

  constructor(
    private readonly draw: () => void,
    private readonly minGapMs: number,
    private readonly host: FrameHost = browserFrames,
  ) {}

  /** The data changed: redraw in a frame at least `minGapMs` after the last redraw. */
  dataChange(): void {
    this.dataChanged = true;
    if (this.frame !== null || this.timer !== null) return;
    const wait = this.lastDrawAt + this.minGapMs - this.host.now();
    if (wait <= 0) {
      this.nextFrame();
      return;
    }
    this.timer = this.host.setTimeout(() => {
      this.timer = null;
      if (this.dataChanged) this.nextFrame();
    }, wait);
  }

  /** The view or the selection changed: redraw in the next frame. */
  nextFrame(): void {
    if (this.frame !== null) return;
    this.frame = this.host.requestFrame(() => {
      this.frame = null;
      this.dataChanged = false;
      this.lastDrawAt = this.host.now();
      this.draw();
    });
  }

  /** Nothing more is drawn (the layer left the map). */
  cancel(): void {
    if (this.frame !== null) this.host.cancelFrame(this.frame);
    if (this.timer !== null) this.host.clearTimeout(this.timer);
    this.frame = null;
    this.timer = null;
  }
}
