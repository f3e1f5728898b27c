/**
 * The selected drone: its state and link (a timed-out drone says so in red), errors and
 * warnings, every telemetry field, its sensors' last readings, the command it runs and the one
 * queued, the recent commands with who sent them, and a chart of its altitude and speed. The
 * sensors come from GET /api/drones/{id} (the websocket does not carry readings), asked every
 * few seconds while the drone is selected.
 */
import { describeError } from "../../api/errors";
import type { RestClient } from "../../api/rest";
import type { SensorReading } from "../../api/types";
import type { LinkState } from "../../api/live";
import { ALERT_TEXT, type DroneError, type DroneWarning } from "../../generated/protocol";
import * as fmt from "../../fleet/format";
import type { DroneView, FleetStore } from "../../fleet/store";
import { formatLatLon } from "../../geo";
import { h, replaceChildren, setText } from "../../ui/dom";
import { TrackChart } from "./trackChart";

const SENSOR_POLL_MS = 2000;

interface Field {
  label: string;
  value(view: DroneView, now: number): string;
}

const TELEMETRY_FIELDS: Field[] = [
  { label: "Armed", value: (v) => (v.telemetry === null ? fmt.MISSING : v.telemetry.armed ? "armed" : "disarmed") },
  { label: "Flight mode", value: (v) => (v.telemetry === null ? fmt.MISSING : fmt.words(v.telemetry.flight_mode)) },
  { label: "Landed state", value: (v) => (v.telemetry === null ? fmt.MISSING : fmt.words(v.telemetry.landed_state)) },
  { label: "Position", value: (v) => (v.telemetry === null ? fmt.MISSING : formatLatLon(v.telemetry.position)) },
  { label: "Altitude above home", value: (v) => fmt.metres(v.telemetry?.position.relative_alt, 2) },
  { label: "Altitude AMSL", value: (v) => fmt.metres(v.telemetry?.position.alt, 2) },
  { label: "Heading", value: (v) => fmt.degrees(v.telemetry?.heading) },
  { label: "Speed", value: (v) => fmt.speed(v.telemetry?.speed) },
  {
    label: "Battery",
    value: (v) =>
      v.telemetry === null
        ? fmt.MISSING
        : `${fmt.percent(v.telemetry.battery.remaining_percent)}, ${fmt.volts(v.telemetry.battery.voltage)}`,
  },
  {
    label: "GPS",
    value: (v) =>
      v.telemetry === null
        ? fmt.MISSING
        : `${fmt.words(v.telemetry.gpsInfo.fixType)}, ${v.telemetry.gpsInfo.satellites} satellites`,
  },
  {
    label: "Home",
    value: (v) => {
      const home = v.telemetry?.home;
      if (home === undefined) return fmt.MISSING;
      return home === null ? "not set yet" : `${formatLatLon(home)} at ${fmt.metres(home.alt, 1)} AMSL`;
    },
  },
  {
    label: "Health",
    value: (v) =>
      v.telemetry === null ? fmt.MISSING : v.telemetry.healthFail.length === 0 ? "ok" : `failing: ${v.telemetry.healthFail.join(", ")}`,
  },
  {
    label: "Drone clock",
    value: (v) => (v.telemetry === null ? fmt.MISSING : new Date(v.telemetry.timestamp).toISOString().replace("T", " ").slice(0, 23)),
  },
];

export interface DronePanelOptions {
  staleAfterMs: number;
  /** Where the command panel goes (operators), between the alerts and the details. */
  commandSlot: HTMLElement | null;
}

export class DronePanel {
  readonly element: HTMLElement;
  private readonly title: HTMLElement;
  private readonly stateBadge: HTMLElement;
  private readonly mission: HTMLElement;
  private readonly link: HTMLElement;
  private readonly alerts: HTMLElement;
  private readonly current: HTMLElement;
  private readonly queued: HTMLElement;
  private readonly activity: HTMLElement;
  private readonly values: HTMLElement[] = [];
  private readonly sensors: HTMLElement;
  private readonly chart = new TrackChart();
  private readonly body: HTMLElement;
  private readonly empty: HTMLElement;
  private droneId: string | null = null;
  private pageLink: LinkState = "connecting";
  private sensorTimer: number | null = null;
  private chartDrawnAt = 0;

  constructor(
    private readonly store: FleetStore,
    private readonly rest: RestClient,
    private readonly options: DronePanelOptions,
  ) {
    this.title = h("h2", { class: "panel-title" });
    this.stateBadge = h("span", { class: "state-badge" });
    this.mission = h("span", { class: "panel-mission" });
    this.link = h("p", { class: "link-state", attrs: { "aria-live": "polite" } });
    this.alerts = h("ul", { class: "alerts", attrs: { "aria-live": "polite", "aria-label": "Errors and warnings" } });
    this.current = h("dd", { dataset: { field: "current-command" } });
    this.queued = h("dd", { dataset: { field: "queued-command" } });
    this.activity = h("ol", { class: "activity", attrs: { "aria-label": "Recent commands" } });
    const telemetry = h("dl", { class: "fields" });
    for (const field of TELEMETRY_FIELDS) {
      const value = h("dd", { dataset: { field: field.label } });
      this.values.push(value);
      telemetry.append(h("dt", { text: field.label }), value);
    }
    this.sensors = h("ul", { class: "sensors" });
    this.empty = h("p", { class: "panel-empty", text: "Select a drone in the list or on the map." });
    this.body = h(
      "div",
      { class: "panel-body", hidden: true },
      h("header", { class: "panel-header" }, this.title, this.stateBadge, this.mission),
      this.link,
      this.alerts,
      options.commandSlot,
      h(
        "section",
        { class: "panel-section", attrs: { "aria-label": "Commands of the drone" } },
        h("h3", { text: "Commands" }),
        h("dl", { class: "fields" }, h("dt", { text: "Current" }), this.current, h("dt", { text: "Queued" }), this.queued),
        this.activity,
      ),
      h("section", { class: "panel-section" }, h("h3", { text: "Telemetry" }), telemetry),
      h("section", { class: "panel-section" }, h("h3", { text: "Sensors" }), this.sensors),
      h("section", { class: "panel-section" }, h("h3", { text: "Recent altitude and speed" }), this.chart.element),
    );
    this.element = h(
      "section",
      { class: "drone-panel", attrs: { "aria-label": "Selected drone" } },
      this.empty,
      this.body,
    );
  }

  get selected(): string | null {
    return this.droneId;
  }

  show(id: string | null): void {
    if (id === this.droneId) return;
    this.droneId = id;
    this.empty.hidden = id !== null;
    this.body.hidden = id === null;
    replaceChildren(this.sensors);
    if (this.sensorTimer !== null) window.clearInterval(this.sensorTimer);
    this.sensorTimer = null;
    this.chartDrawnAt = 0;
    if (id !== null) {
      void this.pollSensors();
      this.sensorTimer = window.setInterval(() => void this.pollSensors(), SENSOR_POLL_MS);
    }
    this.refresh();
  }

  /** The page's own link: while it is not live, nothing shown can be trusted as current. */
  setPageLink(state: LinkState): void {
    this.pageLink = state;
    this.refresh();
  }

  refresh(now: number = Date.now()): void {
    if (this.droneId === null) return;
    const view = this.store.get(this.droneId);
    if (view === undefined) {
      setText(this.title, this.droneId);
      setText(this.link, "This drone is no longer known to the ground station.");
      this.link.className = "link-state lost";
      return;
    }
    setText(this.title, view.id);
    setText(this.stateBadge, view.state);
    this.stateBadge.className = `state-badge state-${view.state}`;
    setText(this.mission, view.mission === null ? "no mission" : `mission ${view.mission}`);
    this.showLink(view, now);
    this.showAlerts(view);
    setText(this.current, view.currentCommand?.description ?? "none");
    setText(this.queued, view.queuedCommand?.description ?? "none");
    this.showActivity(view);
    TELEMETRY_FIELDS.forEach((field, i) => setText(this.values[i]!, field.value(view, now)));
    if (now - this.chartDrawnAt >= 1000) {
      this.chartDrawnAt = now;
      this.chart.show(view.trail);
    }
  }

  private showLink(view: DroneView, now: number): void {
    const age = view.receivedAtMs === null ? null : now - view.receivedAtMs;
    let text: string;
    let level: string;
    if (this.pageLink !== "live") {
      text = "This page is not live: values may be out of date.";
      level = "lost";
    } else if (view.timedOut || view.state === "unknown") {
      text =
        view.telemetry === null
          ? "No telemetry received yet."
          : `TIMED OUT: no telemetry for ${fmt.age(age)}. Only Return is accepted.`;
      level = "lost";
    } else if (age !== null && age > this.options.staleAfterMs) {
      text = `Telemetry late: last received ${fmt.age(age)} ago.`;
      level = "late";
    } else {
      text = `Link ok: telemetry ${fmt.age(age)} ago.`;
      level = "ok";
    }
    setText(this.link, text);
    this.link.className = `link-state ${level}`;
  }

  private showAlerts(view: DroneView): void {
    const items: Array<[string, string]> = [];
    for (const code of view.errors) items.push(["error", ALERT_TEXT[code as DroneError] ?? code]);
    for (const code of view.warnings) items.push(["warn", ALERT_TEXT[code as DroneWarning] ?? code]);
    const failing = view.telemetry?.healthFail ?? [];
    if (failing.length > 0) items.push(["error", `Health check failing: ${failing.join(", ")}`]);
    const key = items.map(([l, t]) => `${l}:${t}`).join("|");
    if (this.alerts.dataset.key === key) return;
    this.alerts.dataset.key = key;
    replaceChildren(this.alerts, ...items.map(([level, text]) => h("li", { class: `alert ${level}`, text })));
    this.alerts.hidden = items.length === 0;
  }

  private showActivity(view: DroneView): void {
    const recent = view.activity.slice(-6).reverse();
    const key = recent.map((a) => `${a.cmdId}:${a.steps.length}:${a.source?.name}`).join("|");
    if (this.activity.dataset.key === key) return;
    this.activity.dataset.key = key;
    replaceChildren(
      this.activity,
      ...recent.map((entry) => {
        const steps = entry.steps.map((s) => (s.reason ? `${s.state} (${s.reason})` : s.state)).join(" → ");
        const who = entry.source === null ? "" : ` by ${entry.source.kind} ${entry.source.name}`;
        const last = entry.steps.at(-1)?.state;
        return h(
          "li",
          { class: `activity-entry${last === "failure" ? " failed" : ""}` },
          h("span", { class: "activity-what", text: `${entry.description}${who}` }),
          h("span", { class: "activity-steps", text: steps || "sent" }),
        );
      }),
    );
  }

  private async pollSensors(): Promise<void> {
    const id = this.droneId;
    if (id === null) return;
    let readings: SensorReading[];
    try {
      readings = (await this.rest.drone(id)).sensors;
    } catch (error) {
      if (id === this.droneId) replaceChildren(this.sensors, h("li", { class: "muted", text: describeError(error) }));
      return;
    }
    if (id !== this.droneId) return;
    const now = Date.now();
    replaceChildren(
      this.sensors,
      ...(readings.length === 0
        ? [h("li", { class: "muted", text: "No sensor attached." })]
        : readings.map((r) =>
            h(
              "li",
              { dataset: { sensor: r.type } },
              h("span", { class: "sensor-type", text: r.type }),
              h("span", { class: "sensor-value", text: fmt.sensorValue(r.value) }),
              h("span", { class: "muted", text: ` ${fmt.age(now - r.timestamp)} ago` }),
            ),
          )),
    );
  }
}
