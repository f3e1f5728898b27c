/**
 * The Leaflet map of the fleet page: the coordinate grid always underneath, the configured tiles
 * (OpenStreetMap by default, a local folder, or none) over it, a metric scale bar, the pointer's
 * coordinates, and a notice while tiles fail to load (offline in the field).
 */
import * as L from "leaflet";
import "leaflet/dist/leaflet.css";
import type { MapConfig } from "../config";
import { formatLatLon } from "../geo";
import { CoordinateGrid, GridLabels } from "./grid";

export interface FleetMap {
  map: L.Map;
  tiles: L.TileLayer | null;
}

/** Where the map opens before any drone is known: the ground station, else the whole world. */
function initialView(config: MapConfig): [L.LatLngExpression, number] {
  return config.ground === null ? [[20, 0], 2] : [[config.ground.lat, config.ground.lon], 17];
}

export function createMap(element: HTMLElement, config: MapConfig): FleetMap {
  const [center, zoom] = initialView(config);
  const map = L.map(element, {
    center,
    zoom,
    maxZoom: Math.max(config.maxZoom, 21),
    zoomControl: true,
    keyboard: true,
    attributionControl: true,
  });
  map.attributionControl.setPrefix(false);
  new CoordinateGrid().addTo(map);
  new GridLabels().addTo(map);
  let tiles: L.TileLayer | null = null;
  if (config.tileUrl !== null) {
    tiles = L.tileLayer(config.tileUrl, {
      maxNativeZoom: config.maxZoom,
      maxZoom: Math.max(config.maxZoom, 21),
      attribution: config.attribution,
      crossOrigin: false,
    }).addTo(map);
    watchTiles(map, tiles);
  } else {
    map.attributionControl.addAttribution("Coordinate grid (no map tiles configured)");
  }
  L.control.scale({ metric: true, imperial: false, maxWidth: 160 }).addTo(map);
  new PointerCoordinates().addTo(map);
  return { map, tiles };
}

/** Shows a notice while tiles fail and none loads: the grid below is what the operator sees. */
function watchTiles(map: L.Map, tiles: L.TileLayer): void {
  const notice = L.DomUtil.create("div", "map-notice", map.getContainer());
  notice.setAttribute("role", "status");
  notice.hidden = true;
  notice.textContent = "Map tiles cannot be loaded: showing the coordinate grid";
  let failed = 0;
  tiles.on("tileerror", () => {
    failed += 1;
    notice.hidden = false;
  });
  tiles.on("tileload", () => {
    failed = 0;
    notice.hidden = true;
  });
  tiles.on("loading", () => {
    if (failed === 0) notice.hidden = true;
  });
}

class PointerCoordinates extends L.Control {
  private element!: HTMLElement;

  constructor() {
    super({ position: "bottomleft" });
  }

  override onAdd(map: L.Map): HTMLElement {
    this.element = L.DomUtil.create("div", "leaflet-control pointer-coordinates");
    this.element.setAttribute("aria-live", "off");
    const show = (latlng: L.LatLng, what: string): void => {
      this.element.textContent = `${what} ${formatLatLon({ lat: latlng.lat, lon: latlng.lng })}`;
    };
    map.on("mousemove", (e: L.LeafletMouseEvent) => show(e.latlng, "Pointer"));
    map.on("mouseout moveend", () => show(map.getCenter(), "Centre"));
    show(map.getCenter(), "Centre");
    return this.element;
  }
}
