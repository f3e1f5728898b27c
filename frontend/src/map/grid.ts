/**
 * The map without tiles: a plain coordinate grid, drawn tile by tile on canvases under the tile
 * layer, so an operator without internet still sees where the drones are relative to each other,
 * with the scale bar. Lines fall on round degrees, spaced so that they stay a few hundred pixels
 * apart at every zoom; GridLabels writes their latitude and longitude along the map's edges.
 */
import * as L from "leaflet";
import { decimalsFor, gridStep } from "./gridStep";

export class CoordinateGrid extends L.GridLayer {
  constructor() {
    super({ tileSize: 256, pane: "tilePane", zIndex: 0, className: "coordinate-grid", updateWhenZooming: false });
  }

  override createTile(coords: L.Coords): HTMLElement {
    const tile = document.createElement("canvas");
    const ratio = window.devicePixelRatio || 1;
    tile.width = 256 * ratio;
    tile.height = 256 * ratio;
    const ctx = tile.getContext("2d")!;
    ctx.scale(ratio, ratio);
    const map = this._map;
    const nw = map.unproject([coords.x * 256, coords.y * 256], coords.z);
    const se = map.unproject([(coords.x + 1) * 256, (coords.y + 1) * 256], coords.z);
    const step = gridStep(coords.z);
    const toX = (lon: number): number => ((lon - nw.lng) / (se.lng - nw.lng)) * 256;
    const toY = (lat: number): number => {
      const p = map.project([lat, nw.lng], coords.z);
      return p.y - coords.y * 256;
    };
    ctx.fillStyle = "#eef1f4";
    ctx.fillRect(0, 0, 256, 256);
    ctx.strokeStyle = "#c3cad2";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let lon = Math.ceil(nw.lng / step) * step; lon <= se.lng; lon += step) {
      const x = Math.round(toX(lon)) + 0.5;
      ctx.moveTo(x, 0);
      ctx.lineTo(x, 256);
    }
    for (let lat = Math.floor(nw.lat / step) * step; lat >= se.lat; lat -= step) {
      const y = Math.round(toY(lat)) + 0.5;
      ctx.moveTo(0, y);
      ctx.lineTo(256, y);
    }
    ctx.stroke();
    return tile;
  }
}

/** The grid lines' coordinates along the top (longitudes) and left (latitudes) edges of the map. */
export class GridLabels extends L.Layer {
  private element!: HTMLElement;

  override onAdd(map: L.Map): this {
    this.element = L.DomUtil.create("div", "grid-labels", map.getContainer());
    this.element.setAttribute("aria-hidden", "true");
    map.on("moveend zoomend resize", this.update, this);
    this.update();
    return this;
  }

  override onRemove(map: L.Map): this {
    map.off("moveend zoomend resize", this.update, this);
    this.element.remove();
    return this;
  }

  private update(): void {
    const map = this._map;
    const bounds = map.getBounds();
    const step = gridStep(map.getZoom());
    const digits = decimalsFor(step);
    const labels: HTMLElement[] = [];
    for (let lon = Math.ceil(bounds.getWest() / step) * step; lon <= bounds.getEast(); lon += step) {
      const x = map.latLngToContainerPoint([bounds.getNorth(), lon]).x;
      labels.push(label(lon.toFixed(digits), `left:${x + 3}px;top:2px`));
    }
    for (let lat = Math.floor(bounds.getNorth() / step) * step; lat >= bounds.getSouth(); lat -= step) {
      const y = map.latLngToContainerPoint([lat, bounds.getWest()]).y;
      labels.push(label(lat.toFixed(digits), `left:48px;top:${y - 15}px`));
    }
    this.element.replaceChildren(...labels);
  }
}

function label(text: string, style: string): HTMLElement {
  const element = document.createElement("span");
  element.textContent = text;
  element.setAttribute("style", style);
  return element;
}
