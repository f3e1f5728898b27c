/**
 * The selected drone's recent altitude (above home) and speed, from its trail, as a uPlot chart
 * with two axes; the same chart module will plot a mission replay.
 */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Trail } from "../../fleet/trail";
import { h } from "../../ui/dom";

export class TrackChart {
  readonly element: HTMLElement;
  private plot: uPlot | null = null;
  private readonly resize: ResizeObserver;

  constructor() {
    this.element = h("div", { class: "track-chart", attrs: { "aria-label": "Altitude and speed, recent minutes" } });
    this.resize = new ResizeObserver(() => this.fit());
    this.resize.observe(this.element);
  }

  show(trail: Trail | null): void {
    const data = trail === null ? [[], [], []] : columns(trail);
    if (this.plot === null) {
      if (this.element.clientWidth === 0) return;
      this.plot = new uPlot(options(this.element.clientWidth), data as uPlot.AlignedData, this.element);
      return;
    }
    this.plot.setData(data as uPlot.AlignedData);
  }

  private fit(): void {
    if (this.plot !== null && this.element.clientWidth > 0) {
      this.plot.setSize({ width: this.element.clientWidth, height: HEIGHT });
    }
  }
}

const HEIGHT = 150;

function options(width: number): uPlot.Options {
  return {
    width,
    height: HEIGHT,
    legend: { show: true, live: false },
    cursor: { drag: { x: false, y: false } },
    scales: { x: { time: true }, m: { auto: true }, ms: { auto: true } },
    axes: [
      { stroke: "#5f6b76" },
      { scale: "m", label: "altitude (m)", stroke: "#1a73e8", size: 44 },
      { scale: "ms", label: "speed (m/s)", side: 1, stroke: "#e37400", size: 44, grid: { show: false } },
    ],
    series: [
      {},
      { label: "Altitude above home", scale: "m", stroke: "#1a73e8", width: 2, value: (_u, v) => (v == null ? "–" : `${v.toFixed(1)} m`) },
      { label: "Speed", scale: "ms", stroke: "#e37400", width: 2, value: (_u, v) => (v == null ? "–" : `${v.toFixed(1)} m/s`) },
    ],
  };
}

function columns(trail: Trail): number[][] {
  const n = trail.length;
  const x = new Array<number>(n);
  const alt = new Array<number>(n);
  const speed = new Array<number>(n);
  for (let i = 0; i < n; i += 1) {
    const k = trail.index(i);
    x[i] = trail.times[k]! / 1000;
    alt[i] = trail.alts[k]!;
    speed[i] = trail.speeds[k]!;
  }
  return [x, alt, speed];
}
