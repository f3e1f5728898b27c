/**
 * The fleet page: the map with every drone, the fleet list, the selected drone's panel with its
 * command panel (operators), the whole-fleet actions and the fleet log, all fed by one websocket
 * and one REST client. Selecting a drone in the list or on the map selects it everywhere.
 */
import * as L from "leaflet";
import { liveUrl, LiveClient, type LinkStatus, preopened } from "../../api/live";
import { RestClient } from "../../api/rest";
import type { PageConfig } from "../../config";
import { CommandTracker } from "../../fleet/commands";
import { LogBook, LogClock } from "../../fleet/logs";
import { FleetStore } from "../../fleet/store";
import type { LatLon } from "../../geo";
import { readPalette } from "../../map/colours";
import { DroneLayer } from "../../map/droneLayer";
import { createMap } from "../../map/setup";
import { h } from "../../ui/dom";
import { LinkBadge } from "../../ui/linkBadge";
import "../../styles/fleet.css";
import { CommandPanel, type MapPicker } from "./commandPanel";
import { DronePanel } from "./dronePanel";
import { DroneList } from "./droneList";
import { FleetActions } from "./fleetActions";
import { FleetLog } from "./fleetLog";

/** Telemetry older than this shows as stale (the agents send at 1-5 Hz). */
const STALE_AFTER_MS = 3000;
const REFRESH_MS = 250;

/** What the page exposes on `window.fleetdeck`, for the browser tests and the benchmark. */
export interface FleetPageHandle {
  store: FleetStore;
  map: L.Map;
  layer: DroneLayer;
  live: LiveClient;
  list: DroneList;
  select(id: string | null): void;
  linkStatus(): LinkStatus;
  /** Dropped-telemetry notices received (the page read too slowly). */
  dropped: { frames: number; samples: number };
}

declare global {
  interface Window {
    fleetdeck?: FleetPageHandle;
  }
}

export function mount(config: PageConfig): void {
  // First the websocket: its handshake and the server's snapshot overlap the page's build below.
  const url = liveUrl(config.urls.ws);
  const socket = preopened(url);
  const root = document.getElementById("page")!;
  const store = new FleetStore(config.trailMinutes * 60_000);
  const rest = new RestClient({ base: config.urls.api, csrfToken: config.csrfToken });
  const tracker = new CommandTracker(store);
  const badge = new LinkBadge(document.getElementById("link-badge")!);

  const mapElement = h("div", { class: "map", id: "map", attrs: { "aria-label": "Fleet map" } });
  const mapArea = h("div", { class: "map-area" }, mapElement);
  const main = h("div", { class: "fleet-main" }, mapArea);
  const side = h("aside", { class: "fleet-side" });
  root.append(h("div", { class: "fleet-layout" }, main, side));
  // The map measures its element: it is made once the element is laid out.
  const { map } = createMap(mapElement, config.map);
  const layer = new DroneLayer({ store, palette: readPalette(), ground: config.map.ground, staleAfterMs: STALE_AFTER_MS });
  layer.addTo(map);
  const picker = new ClickPicker(map, layer);

  let selected: string | null = null;
  const select = (id: string | null): void => {
    selected = id;
    list.select(id);
    layer.selected = id;
    panel.show(id);
    commands?.setDrone(id);
    const position = id === null ? null : store.get(id)?.telemetry?.position;
    if (position != null && !map.getBounds().pad(-0.1).contains([position.lat, position.lon])) {
      map.panTo([position.lat, position.lon]);
    }
  };
  const list = new DroneList(store, { onSelect: select, staleAfterMs: STALE_AFTER_MS });
  const commands = config.canCommand ? new CommandPanel(store, rest, tracker, picker) : null;
  const panel = new DronePanel(store, rest, { staleAfterMs: STALE_AFTER_MS, commandSlot: commands?.element ?? null });
  const actions = config.canCommand ? new FleetActions(store, rest, tracker) : null;
  const log = new FleetLog(new LogBook(), store, rest, new LogClock(config.timeZone));

  map.on("click", (event: L.LeafletMouseEvent) => {
    if (picker.take({ lat: event.latlng.lat, lon: event.latlng.lng })) return;
    const hit = layer.hitTest(event.containerPoint.x, event.containerPoint.y);
    if (hit !== null) select(hit);
  });

  if (actions !== null) mapArea.append(actions.toolbar, actions.card);
  main.append(log.element);
  side.append(list.element, panel.element);
  map.invalidateSize();

  let fitted = false;
  const fitToFleet = (): void => {
    if (fitted) return;
    const points: L.LatLngTuple[] = [];
    for (const view of store.drones.values()) {
      if (view.telemetry !== null) points.push([view.telemetry.position.lat, view.telemetry.position.lon]);
    }
    if (points.length === 0) return;
    if (config.map.ground !== null) points.push([config.map.ground.lat, config.map.ground.lon]);
    fitted = true;
    map.fitBounds(L.latLngBounds(points), { padding: [60, 60], maxZoom: 19, animate: false });
  };

  const dropped = { frames: 0, samples: 0 };
  const live = new LiveClient(
    url,
    {
      snapshot(frame) {
        store.applySnapshot(frame);
        fitToFleet();
        layer.requestDraw();
        if (selected !== null && store.get(selected) === undefined) panel.refresh();
      },
      telemetry(frame) {
        store.applyTelemetry(frame);
        fitToFleet();
        layer.requestDraw();
      },
      events(frame) {
        store.applyEvents(frame);
        layer.requestDraw();
      },
      dropped(frame) {
        dropped.frames += 1;
        dropped.samples += frame.count;
      },
      status(status) {
        badge.show(status);
        panel.setPageLink(status.state);
      },
      unauthenticated() {
        window.location.assign(`${config.urls.login}?next=${encodeURIComponent(window.location.pathname)}`);
      },
      badFrame(error) {
        console.warn(`fleetdeck: ignored a websocket frame: ${error.message}`);
      },
    },
    { socket },
  );
  live.start();
  void log.loadHistory();

  window.setInterval(() => {
    const now = Date.now();
    list.refresh(now);
    panel.refresh(now);
    commands?.refresh();
    log.render();
  }, REFRESH_MS);

  window.fleetdeck = { store, map, layer, live, list, select, linkStatus: () => live.status, dropped };
}

/** Go-to targets picked with a click on the map; Escape gives up. */
class ClickPicker implements MapPicker {
  private onPick: ((point: LatLon) => void) | null = null;
  private onCancel: (() => void) | null = null;
  private readonly escape = (event: KeyboardEvent): void => {
    if (event.key === "Escape") this.cancel();
  };

  constructor(
    private readonly map: L.Map,
    private readonly layer: DroneLayer,
  ) {}

  pick(onPick: (point: LatLon) => void, onCancel: () => void): void {
    this.onPick = onPick;
    this.onCancel = onCancel;
    this.map.getContainer().classList.add("picking");
    document.addEventListener("keydown", this.escape);
  }

  /** Hand a clicked point to the pending pick; false when nobody is picking. */
  take(point: LatLon): boolean {
    const onPick = this.onPick;
    if (onPick === null) return false;
    this.stop();
    onPick(point);
    return true;
  }

  cancel(): void {
    const onCancel = this.onCancel;
    this.stop();
    onCancel?.();
  }

  preview(point: LatLon | null): void {
    this.layer.pickedTarget = point;
  }

  private stop(): void {
    this.onPick = null;
    this.onCancel = null;
    this.map.getContainer().classList.remove("picking");
    document.removeEventListener("keydown", this.escape);
  }
}
