/**
 * Latitude/longitude to map-container pixels without allocating: the spherical Web Mercator of
 * Leaflet's default CRS (EPSG:3857), computed from the map's zoom and pixel origin once per frame
 * and then applied to every drone and trail point. Leaflet's own latLngToContainerPoint builds
 * three objects per call, which at thousands of points a frame is the redraw's main cost.
 */
import type L from "leaflet";

const RAD = Math.PI / 180;
const MAX_SIN = Math.sin(85.0511287798 * RAD);

export class Projector {
  private scale = 256;
  private offsetX = 0;
  private offsetY = 0;

  /** Take the map's current view. */
  update(map: L.Map): void {
    this.scale = 256 * 2 ** map.getZoom();
    const origin = map.getPixelOrigin();
    const topLeft = map.containerPointToLayerPoint([0, 0]);
    this.offsetX = origin.x + topLeft.x;
    this.offsetY = origin.y + topLeft.y;
  }

  x(lon: number): number {
    return ((lon + 180) / 360) * this.scale - this.offsetX;
  }

  y(lat: number): number {
    const s = Math.max(-MAX_SIN, Math.min(MAX_SIN, Math.sin(lat * RAD)));
    return (0.5 - Math.log((1 + s) / (1 - s)) / (4 * Math.PI)) * this.scale - this.offsetY;
  }
}
