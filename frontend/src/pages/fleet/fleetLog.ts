/**
 * The live fleet log under the map: the event log's recent history from GET /api/drones/logs,
 * then every LogLine event from the websocket, newest first, filtered by level and drone, each
 * line with who caused it (the sender of a command).
 */
import { describeError } from "../../api/errors";
import type { RestClient } from "../../api/rest";
import { LOG_LEVELS, type LogLevel } from "../../generated/protocol";
import { entryOfEvent, type LogBook, type LogClock, parseLogLine } from "../../fleet/logs";
import type { FleetStore } from "../../fleet/store";
import { h, replaceChildren, setText } from "../../ui/dom";

const HISTORY_LINES = 500;
const SHOWN = 300;

export class FleetLog {
  readonly element: HTMLElement;
  private readonly body: HTMLElement;
  private readonly status: HTMLElement;
  private readonly droneSelect: HTMLSelectElement;
  private readonly levels = new Set<LogLevel>(LOG_LEVELS);
  private renderedVersion = -1;
  private droneOptions = "";

  constructor(
    private readonly book: LogBook,
    private readonly store: FleetStore,
    private readonly rest: RestClient,
    clock: LogClock,
  ) {
    store.onEvent((event) => {
      if (event.event === "LogLine") book.addLive([entryOfEvent(event, clock)]);
    });
    this.droneSelect = h(
      "select",
      { class: "input", attrs: { "aria-label": "Log of drone" }, on: { change: () => this.render(true) } },
      h("option", { text: "All drones", attrs: { value: "" } }),
    );
    const levelBoxes = LOG_LEVELS.map((level) => {
      const box = h("input", {
        type: "checkbox",
        attrs: { name: `log-${level}` },
        on: {
          change: () => {
            if (box.checked) this.levels.add(level);
            else this.levels.delete(level);
            this.render(true);
          },
        },
      });
      box.checked = true;
      return h("label", { class: `log-level-toggle level-${level}` }, box, level);
    });
    this.status = h("span", { class: "muted" });
    this.body = h("ol", { class: "log-lines", attrs: { "aria-label": "Fleet log, newest first" }, tabIndex: 0 });
    this.element = h(
      "section",
      { class: "fleet-log", attrs: { "aria-label": "Fleet log" } },
      h("header", { class: "log-tools" }, h("h2", { text: "Fleet log" }), ...levelBoxes, this.droneSelect, this.status),
      this.body,
    );
  }

  async loadHistory(): Promise<void> {
    setText(this.status, "loading history…");
    try {
      const lines = await this.rest.logLines({ limit: HISTORY_LINES });
      const entries = lines.map(parseLogLine).filter((e) => e !== null);
      this.book.addHistory(entries);
      setText(this.status, "");
    } catch (error) {
      setText(this.status, `history not loaded: ${describeError(error)}`);
    }
    this.render(true);
  }

  /** Redraw when something changed; the page calls this on its clock. */
  render(force = false): void {
    this.updateDroneOptions();
    if (!force && this.book.version === this.renderedVersion) return;
    this.renderedVersion = this.book.version;
    const drone = this.droneSelect.value;
    const entries = this.book.select({ levels: this.levels, drones: new Set(drone === "" ? [] : [drone]) }, SHOWN);
    replaceChildren(
      this.body,
      ...entries.map((e) =>
        h(
          "li",
          { class: `log-line level-${e.level}` },
          h("time", { text: e.time.slice(11), title: e.time }),
          h("span", { class: "log-level", text: e.level.toUpperCase() }),
          h("span", { class: "log-drone", text: e.drone }),
          h("span", { class: "log-text", text: e.text }),
          h("span", { class: "log-sender", text: e.sender ?? "" }),
        ),
      ),
    );
  }

  private updateDroneOptions(): void {
    const ids = [...this.store.drones.keys()].sort();
    const key = ids.join(",");
    if (key === this.droneOptions) return;
    this.droneOptions = key;
    const chosen = this.droneSelect.value;
    replaceChildren(
      this.droneSelect,
      h("option", { text: "All drones", attrs: { value: "" } }),
      ...ids.map((id) => h("option", { text: id, attrs: { value: id } })),
    );
    this.droneSelect.value = ids.includes(chosen) ? chosen : "";
  }
}
