/**
 * What Django tells every page (webapp/pages/context.py), read from the JSON the template
 * embeds with `json_script`: who is logged in, what they may do, and how the map is set up.
 */

export type Role = "viewer" | "operator" | "admin";

export interface GroundPosition {
  lat: number;
  lon: number;
  alt: number | null;
}

export interface MapConfig {
  /** XYZ tile URL template (`{z}/{x}/{y}`), or null: the grid only. */
  tileUrl: string | null;
  attribution: string;
  maxZoom: number;
  ground: GroundPosition | null;
}

export interface PageConfig {
  page: string;
  user: { name: string; role: Role | null };
  canCommand: boolean;
  csrfToken: string;
  urls: { api: string; ws: string; login: string };
  map: MapConfig;
  trailMinutes: number;
  /** The server's TIME_ZONE: log times are shown in it, as GET /api/drones/logs writes them. */
  timeZone: string;
}

export const CONFIG_ELEMENT_ID = "fleetdeck-config";

export function readConfig(doc: Document = document): PageConfig {
  const element = doc.getElementById(CONFIG_ELEMENT_ID);
  if (element === null || element.textContent === null) {
    throw new Error(`the page has no #${CONFIG_ELEMENT_ID} element: it was not rendered by Django`);
  }
  return JSON.parse(element.textContent) as PageConfig;
}
