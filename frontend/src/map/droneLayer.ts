/**
 * Every drone on one canvas over the map: a marker rotated to its heading and coloured by its
 * state (hollow and grey when its telemetry is stale), its trail, its home, the target of its
 * current command, and the ground station. Leaflet's DOM markers cost a layout per drone and
 * cannot keep up with a thousand drones at 5 Hz; here a frame copies each drone's pre-drawn marker
 * (./markerSprites.ts), and the trails and homes, paths of a thousand drones, are drawn on a second
 * canvas at most `trailRedrawMs` apart (or when the view moves) and copied in.
 *
 * Drawing happens in requestAnimationFrame, only when the store, the selection or the view
 * changed since the last frame, and for the store's changes at most every `dataRedrawMs`
 * (./pacer.ts), so the frame rate holds whatever the telemetry rate.
 */
import * as L from "leaflet";
import type { GroundPosition } from "../config";
import type { FleetStore } from "../fleet/store";
import type { LatLon } from "../geo";
import type { Palette } from "./colours";
import { type MarkerStyle, MarkerSprites } from "./markerSprites";
import { RedrawPacer } from "./pacer";
import { Projector } from "./projector";

export interface DroneLayerOptions {
  store: FleetStore;
  palette: Palette;
  ground: GroundPosition | null;
  /** Telemetry older than this is drawn as stale. */
  staleAfterMs?: number;
  trailRedrawMs?: number;
  /** Redraws for changes of the store at most this often (the view's changes are not held). */
  dataRedrawMs?: number;
  now?: () => number;
}

export interface DrawStats {
  /** Frames drawn since the page opened. */
  frames: number;
  /** Duration of the last draw, ms. */
  lastDrawMs: number;
  drawnDrones: number;
  /** performance.now() of the first frame that showed a drone. */
  firstDroneDrawnAt: number | null;
}

// The marker: an arrow pointing up (north) in its own coordinates, pixels.
const ARROW_X = [0, 8, 0, -8];
const ARROW_Y = [-12, 9, 4, 9];
const ARROW_RADIUS = Math.max(...ARROW_X.map((x, i) => Math.hypot(x, ARROW_Y[i]!)));
const SELECTED_SCALE = 1.35;
const LABEL_ALL_BELOW = 40;
const LABEL_FONT = "600 12px system-ui, sans-serif";

export class DroneLayer extends L.Layer {
  readonly stats: DrawStats = { frames: 0, lastDrawMs: 0, drawnDrones: 0, firstDroneDrawnAt: null };
  private selectedId: string | null = null;
  private picked: LatLon | null = null;
  private canvas!: HTMLCanvasElement;
  private context!: CanvasRenderingContext2D;
  private trailCanvas!: HTMLCanvasElement;
  private trailContext!: CanvasRenderingContext2D;
  private readonly projector = new Projector();
  private readonly store: FleetStore;
  private readonly palette: Palette;
  private readonly ground: GroundPosition | null;
  private readonly staleAfterMs: number;
  private readonly trailRedrawMs: number;
  private readonly now: () => number;
  private readonly pacer: RedrawPacer;
  private readonly sprites = new MarkerSprites(paintMarker, ARROW_RADIUS, createCanvas);
  /** Each look once (the sprites tell looks apart by identity): by state, stale, and selected. */
  private readonly looks: Record<string, MarkerStyle>;
  private readonly selectedLooks: Record<string, MarkerStyle>;
  private drawnVersion = -1;
  private trailsDirty = true;
  private trailsDrawnAt = 0;
  private hidden = false;
  private clock: number | null = null;
  private trailTimer: number | null = null;
  // Where each drone was drawn in the last frame, for hit tests.
  private hitIds: string[] = [];
  private hitX = new Float64Array(0);
  private hitY = new Float64Array(0);

  constructor(options: DroneLayerOptions) {
    super();
    this.store = options.store;
    this.palette = options.palette;
    this.ground = options.ground;
    this.staleAfterMs = options.staleAfterMs ?? 3000;
    this.trailRedrawMs = options.trailRedrawMs ?? 500;
    this.now = options.now ?? (() => Date.now());
    this.pacer = new RedrawPacer(() => this.draw(), options.dataRedrawMs ?? 40);
    const palette = this.palette;
    this.looks = { stale: { fill: "rgba(255, 255, 255, 0.7)", stroke: palette.stale, lineWidth: 2, scale: 1 } };
    for (const [state, colour] of Object.entries(palette.state)) {
      this.looks[state] = { fill: colour, stroke: palette.outline, lineWidth: 1.5, scale: 1 };
    }
    this.selectedLooks = {};
    for (const [name, look] of Object.entries(this.looks)) {
      this.selectedLooks[name] = { ...look, scale: SELECTED_SCALE };
    }
  }

  get selected(): string | null {
    return this.selectedId;
  }

  set selected(id: string | null) {
    if (id === this.selectedId) return;
    this.selectedId = id;
    this.trailsDirty = true;
    this.drawNextFrame();
  }

  /** The go-to point being chosen on the map (drawn as a crosshair), or null. */
  set pickedTarget(point: LatLon | null) {
    this.picked = point;
    this.drawNextFrame();
  }

  override onAdd(map: L.Map): this {
    const container = map.getContainer();
    this.canvas = L.DomUtil.create("canvas", "drone-canvas", container);
    this.canvas.setAttribute("aria-hidden", "true");
    this.context = this.canvas.getContext("2d")!;
    this.trailCanvas = document.createElement("canvas");
    this.trailContext = this.trailCanvas.getContext("2d")!;
    map.on("move zoom viewreset resize", this.onView, this);
    map.on("zoomstart", this.onZoomStart, this);
    map.on("zoomend", this.onZoomEnd, this);
    // Staleness changes with time alone: redraw once a second even when nothing arrives.
    this.clock = window.setInterval(() => this.requestDraw(), 1000);
    this.resize();
    this.drawNextFrame();
    return this;
  }

  override onRemove(map: L.Map): this {
    map.off("move zoom viewreset resize", this.onView, this);
    map.off("zoomstart", this.onZoomStart, this);
    map.off("zoomend", this.onZoomEnd, this);
    this.pacer.cancel();
    if (this.clock !== null) window.clearInterval(this.clock);
    if (this.trailTimer !== null) window.clearTimeout(this.trailTimer);
    this.canvas.remove();
    return this;
  }

  /** Ask for a redraw; call after changing the store. */
  requestDraw(): void {
    if (this._map !== undefined) this.pacer.dataChange();
  }

  private drawNextFrame(): void {
    if (this._map !== undefined) this.pacer.nextFrame();
  }

  /** The drone drawn nearest to a container point, within `radiusPx`. */
  hitTest(x: number, y: number, radiusPx = 16): string | null {
    let best: string | null = null;
    let bestD = radiusPx * radiusPx;
    for (let i = 0; i < this.hitIds.length; i += 1) {
      const dx = this.hitX[i]! - x;
      const dy = this.hitY[i]! - y;
      const d = dx * dx + dy * dy;
      if (d <= bestD) {
        bestD = d;
        best = this.hitIds[i]!;
      }
    }
    return best;
  }

  /** Where the drone was drawn in the last frame (container pixels), or null. */
  drawnAt(id: string): { x: number; y: number } | null {
    const i = this.hitIds.indexOf(id);
    return i < 0 ? null : { x: this.hitX[i]!, y: this.hitY[i]! };
  }

  private onView(): void {
    this.trailsDirty = true;
    this.drawNextFrame();
  }

  private onZoomStart(): void {
    // Leaflet animates the zoom with a CSS transform of its panes; this canvas is not one of
    // them, so it is hidden until the zoom ends rather than drawn at the wrong scale.
    this.hidden = true;
    this.canvas.style.visibility = "hidden";
  }

  private onZoomEnd(): void {
    this.hidden = false;
    this.canvas.style.visibility = "";
    this.onView();
  }

  private resize(): boolean {
    const size = this._map.getSize();
    const ratio = window.devicePixelRatio || 1;
    const width = Math.round(size.x * ratio);
    const height = Math.round(size.y * ratio);
    if (this.canvas.width === width && this.canvas.height === height) return false;
    for (const canvas of [this.canvas, this.trailCanvas]) {
      canvas.width = width;
      canvas.height = height;
    }
    this.canvas.style.width = `${size.x}px`;
    this.canvas.style.height = `${size.y}px`;
    return true;
  }

  private draw(): void {
    if (this.hidden || this._map === undefined) return;
    const started = performance.now();
    const resized = this.resize();
    if (this.canvas.width === 0 || this.canvas.height === 0) return; // not laid out (hidden)
    const version = this.store.version;
    if (resized) this.trailsDirty = true;
    if (version !== this.drawnVersion) {
      const since = started - this.trailsDrawnAt;
      if (since >= this.trailRedrawMs) {
        this.trailsDirty = true;
      } else if (this.trailTimer === null) {
        // The trails wait for their next slot; a frame comes then to draw them.
        this.trailTimer = window.setTimeout(() => {
          this.trailTimer = null;
          this.trailsDirty = true;
          this.requestDraw();
        }, this.trailRedrawMs - since);
      }
    }
    this.drawnVersion = version;
    this.projector.update(this._map);
    const ratio = window.devicePixelRatio || 1;
    const ctx = this.context;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    if (this.trailsDirty) {
      this.drawTrails(ratio);
      this.trailsDirty = false;
      this.trailsDrawnAt = started;
    }
    ctx.drawImage(this.trailCanvas, 0, 0);
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    this.drawGround(ctx);
    this.drawTargets(ctx);
    const drawn = this.drawMarkers(ctx, ratio);
    this.drawPicked(ctx);
    this.stats.frames += 1;
    this.stats.drawnDrones = drawn;
    if (drawn > 0 && this.stats.firstDroneDrawnAt === null) this.stats.firstDroneDrawnAt = performance.now();
    this.stats.lastDrawMs = performance.now() - started;
  }

  private drawTrails(ratio: number): void {
    const ctx = this.trailContext;
    const p = this.projector;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.trailCanvas.width, this.trailCanvas.height);
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    const now = this.now();
    let selectedTrail = null;
    ctx.beginPath();
    for (const view of this.store.drones.values()) {
      const trail = view.trail;
      trail.expire(now);
      if (view.id === this.selectedId) {
        selectedTrail = trail;
        continue;
      }
      for (let i = 0; i < trail.length; i += 1) {
        const k = trail.index(i);
        const x = p.x(trail.lons[k]!);
        const y = p.y(trail.lats[k]!);
        if (i === 0) ctx.moveTo(x, y);
        else ctx.lineTo(x, y);
      }
    }
    ctx.strokeStyle = this.palette.trail;
    ctx.lineWidth = 2;
    ctx.stroke();
    if (selectedTrail !== null && selectedTrail.length > 1) {
      ctx.beginPath();
      for (let i = 0; i < selectedTrail.length; i += 1) {
        const k = selectedTrail.index(i);
        const x = p.x(selectedTrail.lons[k]!);
        const y = p.y(selectedTrail.lats[k]!);
        if (i === 0) ctx.moveTo(x, y);
        else ctx.lineTo(x, y);
      }
      ctx.strokeStyle = this.palette.trailSelected;
      ctx.lineWidth = 3;
      ctx.stroke();
    }
    this.drawHomes(ctx);
  }

  /** Every drone's home, on the trails' canvas: homes seldom move, and a thousand outlined
   * squares cost a frame ~15 ms to rasterize. */
  private drawHomes(ctx: CanvasRenderingContext2D): void {
    const p = this.projector;
    ctx.beginPath();
    for (const view of this.store.drones.values()) {
      const home = view.telemetry?.home;
      if (home == null) continue;
      ctx.rect(p.x(home.lon) - 4, p.y(home.lat) - 4, 8, 8);
    }
    ctx.lineJoin = "miter";
    ctx.strokeStyle = this.palette.home;
    ctx.lineWidth = 1.5;
    ctx.stroke();
  }

  private drawGround(ctx: CanvasRenderingContext2D): void {
    if (this.ground === null) return;
    const x = this.projector.x(this.ground.lon);
    const y = this.projector.y(this.ground.lat);
    // An antenna mast with its base: the ground station, distinct from every drone symbol.
    ctx.beginPath();
    ctx.moveTo(x, y - 14);
    ctx.lineTo(x + 9, y + 6);
    ctx.lineTo(x - 9, y + 6);
    ctx.closePath();
    ctx.fillStyle = this.palette.ground;
    ctx.strokeStyle = this.palette.labelHalo;
    ctx.lineWidth = 2;
    ctx.fill();
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(x, y - 14, 3.5, 0, 2 * Math.PI);
    ctx.fill();
    this.label(ctx, "Ground station", x + 12, y + 4);
  }

  /** The selected drone's home label, and each current command's target with a dashed line to it. */
  private drawTargets(ctx: CanvasRenderingContext2D): void {
    const p = this.projector;
    const selected = this.selectedId === null ? undefined : this.store.get(this.selectedId);
    const home = selected?.telemetry?.home;
    if (home != null) this.label(ctx, "H", p.x(home.lon) + 6, p.y(home.lat) + 4);

    ctx.beginPath();
    ctx.setLineDash([5, 4]);
    const crosses: Array<[number, number]> = [];
    for (const view of this.store.drones.values()) {
      const target = this.store.target(view);
      if (target === null || view.telemetry === null) continue;
      const tx = p.x(target.lon);
      const ty = p.y(target.lat);
      ctx.moveTo(p.x(view.telemetry.position.lon), p.y(view.telemetry.position.lat));
      ctx.lineTo(tx, ty);
      crosses.push([tx, ty]);
    }
    ctx.strokeStyle = this.palette.target;
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    for (const [x, y] of crosses) cross(ctx, x, y, 6);
    ctx.lineWidth = 2.5;
    ctx.stroke();
  }

  private drawMarkers(ctx: CanvasRenderingContext2D, ratio: number): number {
    const p = this.projector;
    const now = this.now();
    const size = this._map.getSize();
    let count = 0;
    const total = this.store.drones.size;
    if (this.hitX.length < total) {
      this.hitX = new Float64Array(total * 2);
      this.hitY = new Float64Array(total * 2);
    }
    this.hitIds.length = 0;
    const labels: Array<[string, number, number]> = [];
    let selected: [number, number, number, MarkerStyle] | null = null;
    ctx.setTransform(1, 0, 0, 1, 0, 0); // sprites are copied in device pixels
    for (const view of this.store.drones.values()) {
      const t = view.telemetry;
      if (t === null) continue;
      const x = p.x(t.position.lon);
      const y = p.y(t.position.lat);
      this.hitX[this.hitIds.length] = x;
      this.hitY[this.hitIds.length] = y;
      this.hitIds.push(view.id);
      if (x < -20 || y < -20 || x > size.x + 20 || y > size.y + 20) continue;
      count += 1;
      const isStale = view.state === "unknown" || view.receivedAtMs === null || now - view.receivedAtMs > this.staleAfterMs;
      // A state this page has no colour for (a newer ground station) is drawn as stale.
      const look = isStale || !(view.state in this.looks) ? "stale" : view.state;
      if (view.id === this.selectedId) {
        selected = [x, y, t.heading, this.selectedLooks[look]!]; // drawn last, on top of the others
      } else {
        this.sprites.draw(ctx, x, y, t.heading, this.looks[look]!, ratio);
      }
      if (view.id === this.selectedId || total <= LABEL_ALL_BELOW) labels.push([view.id, x, y]);
    }
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    if (selected !== null) {
      const [x, y, heading, look] = selected;
      ctx.beginPath();
      ctx.arc(x, y, 19, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(26, 115, 232, 0.18)";
      ctx.fill();
      ctx.strokeStyle = this.palette.selected;
      ctx.lineWidth = 2.5;
      ctx.stroke();
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      this.sprites.draw(ctx, x, y, heading, look, ratio);
      ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    }
    this.drawLabels(ctx, labels);
    return count;
  }

  private drawPicked(ctx: CanvasRenderingContext2D): void {
    if (this.picked === null) return;
    const x = this.projector.x(this.picked.lon);
    const y = this.projector.y(this.picked.lat);
    ctx.beginPath();
    ctx.arc(x, y, 9, 0, 2 * Math.PI);
    cross(ctx, x, y, 14);
    ctx.strokeStyle = this.palette.labelHalo;
    ctx.lineWidth = 5;
    ctx.stroke();
    ctx.strokeStyle = this.palette.selected;
    ctx.lineWidth = 2.5;
    ctx.stroke();
  }

  /** Drone ids beside their markers, the selected one first; a label that would overlap one
   * already written is left out, so that close drones do not blur into one word. */
  private drawLabels(ctx: CanvasRenderingContext2D, labels: Array<[string, number, number]>): void {
    ctx.font = LABEL_FONT;
    labels.sort((a, b) => (a[0] === this.selectedId ? -1 : b[0] === this.selectedId ? 1 : 0));
    const boxes: Array<[number, number, number, number]> = [];
    for (const [text, x, y] of labels) {
      const left = x + 13;
      const top = y - 22;
      const width = ctx.measureText(text).width;
      if (boxes.some(([l, t, w, hh]) => left < l + w && left + width > l && top < t + hh && top + 14 > t)) continue;
      boxes.push([left, top, width, 14]);
      this.label(ctx, text, left, y - 10);
    }
  }

  private label(ctx: CanvasRenderingContext2D, text: string, x: number, y: number): void {
    ctx.font = LABEL_FONT;
    ctx.lineJoin = "round"; // a halo without spikes at the letters' corners
    ctx.lineWidth = 3;
    ctx.strokeStyle = this.palette.labelHalo;
    ctx.strokeText(text, x, y);
    ctx.fillStyle = this.palette.label;
    ctx.fillText(text, x, y);
  }
}

/** One marker: the arrow filled and outlined, with round joins and caps (its outline's two ends
 * meet at the tip, see arrow()). */
function paintMarker(ctx: CanvasRenderingContext2D, x: number, y: number, heading: number, style: MarkerStyle): void {
  ctx.beginPath();
  arrow(ctx, x, y, heading, style.scale);
  ctx.lineJoin = "round";
  ctx.lineCap = "round";
  ctx.lineWidth = style.lineWidth;
  ctx.fillStyle = style.fill;
  ctx.strokeStyle = style.stroke;
  ctx.fill();
  ctx.stroke();
}

function createCanvas(width: number, height: number): { canvas: HTMLCanvasElement; context: CanvasRenderingContext2D } {
  const canvas = document.createElement("canvas");
  canvas.width = width;
  canvas.height = height;
  return { canvas, context: canvas.getContext("2d")! };
}

/** The marker's outline, ending where it started: a line back to the tip, stroked with round caps
 * and joins, looks like a closed path. */
function arrow(path: CanvasPath, x: number, y: number, heading: number, scale: number): void {
  const cos = Math.cos(heading) * scale;
  const sin = Math.sin(heading) * scale;
  for (let i = 0; i <= ARROW_X.length; i += 1) {
    const k = i % ARROW_X.length;
    // Rotate clockwise by the heading (screen y points down, so this is the usual matrix).
    const px = x + ARROW_X[k]! * cos - ARROW_Y[k]! * sin;
    const py = y + ARROW_X[k]! * sin + ARROW_Y[k]! * cos;
    if (i === 0) path.moveTo(px, py);
    else path.lineTo(px, py);
  }
}

function cross(ctx: CanvasRenderingContext2D, x: number, y: number, r: number): void {
  ctx.moveTo(x - r, y - r);
  ctx.lineTo(x + r, y + r);
  ctx.moveTo(x + r, y - r);
  ctx.lineTo(x - r, y + r);
}
