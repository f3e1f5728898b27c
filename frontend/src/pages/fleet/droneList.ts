/**
 * The fleet list beside the map: id, state, battery, altitude, speed, mission and link age of
 * every drone, sortable by any column and filtered by text and state. Only the visible rows
 * exist in the DOM (a thousand rows updated five times a second would cost more than the map),
 * and the list refreshes on the page's clock, not on every frame. Up/Down, Home and End move the
 * selection; a click selects.
 */
import { DRONE_STATES, type DroneState } from "../../generated/protocol";
import * as fmt from "../../fleet/format";
import type { DroneView, FleetStore } from "../../fleet/store";
import { h, setText } from "../../ui/dom";

export type SortKey = "id" | "state" | "battery" | "alt" | "speed" | "mission" | "link";

interface Column {
  key: SortKey;
  label: string;
  title: string;
  sortValue(view: DroneView, now: number): number | string;
  text(view: DroneView, now: number): string;
}

const ROW_HEIGHT = 30;
const OVERSCAN = 6;
/** Severity order of the states, for sorting: what needs attention first. */
const STATE_ORDER: Record<DroneState, number> = { error: 0, unknown: 1, manual: 2, active: 3, hold: 4, ready: 5 };

function linkAge(view: DroneView, now: number): number {
  return view.receivedAtMs === null ? Number.POSITIVE_INFINITY : now - view.receivedAtMs;
}

export const COLUMNS: Column[] = [
  { key: "id", label: "Drone", title: "Drone id", sortValue: (v) => v.id, text: (v) => v.id },
  {
    key: "state",
    label: "State",
    title: "Drone state",
    sortValue: (v) => STATE_ORDER[v.state],
    text: (v) => v.state,
  },
  {
    key: "battery",
    label: "Batt.",
    title: "Battery remaining",
    sortValue: (v) => v.telemetry?.battery.remaining_percent ?? -1,
    text: (v) => fmt.percent(v.telemetry?.battery.remaining_percent),
  },
  {
    key: "alt",
    label: "Alt.",
    title: "Altitude above home (m)",
    sortValue: (v) => v.telemetry?.position.relative_alt ?? Number.NEGATIVE_INFINITY,
    text: (v) => fmt.metres(v.telemetry?.position.relative_alt),
  },
  {
    key: "speed",
    label: "Speed",
    title: "Ground speed (m/s)",
    sortValue: (v) => v.telemetry?.speed ?? -1,
    text: (v) => fmt.speed(v.telemetry?.speed),
  },
  {
    key: "mission",
    label: "Mission",
    title: "Mission the drone works for",
    sortValue: (v) => v.mission ?? "",
    text: (v) => v.mission ?? fmt.MISSING,
  },
  {
    key: "link",
    label: "Link",
    title: "Time since the last telemetry",
    sortValue: (v, now) => linkAge(v, now),
    text: (v, now) => fmt.age(v.receivedAtMs === null ? null : now - v.receivedAtMs),
  },
];

export interface DroneListOptions {
  onSelect(id: string | null): void;
  staleAfterMs: number;
}

export class DroneList {
  readonly element: HTMLElement;
  private readonly viewport: HTMLElement;
  private readonly spacer: HTMLElement;
  private readonly count: HTMLElement;
  private readonly filterInput: HTMLInputElement;
  private readonly stateSelect: HTMLSelectElement;
  private readonly headers = new Map<SortKey, HTMLButtonElement>();
  private readonly rowPool: HTMLElement[] = [];
  private rows: DroneView[] = [];
  private sortKey: SortKey = "id";
  private ascending = true;
  private selectedId: string | null = null;
  private renderedVersion = -1;
  private dirty = true;

  constructor(
    private readonly store: FleetStore,
    private readonly options: DroneListOptions,
  ) {
    this.filterInput = h("input", {
      type: "search",
      class: "input",
      attrs: { placeholder: "Filter: id, state, mission", "aria-label": "Filter the drones" },
      on: { input: () => this.invalidate() },
    });
    this.stateSelect = h(
      "select",
      { class: "input", attrs: { "aria-label": "Show drones in state" }, on: { change: () => this.invalidate() } },
      h("option", { text: "All states", attrs: { value: "" } }),
      ...DRONE_STATES.map((state) => h("option", { text: state, attrs: { value: state } })),
    );
    this.count = h("span", { class: "list-count", attrs: { "aria-live": "polite" } });
    const header = h("div", { class: "drone-row drone-header", role: "row" });
    for (const column of COLUMNS) {
      const button = h("button", {
        type: "button",
        class: `sort col-${column.key}`,
        text: column.label,
        title: `${column.title}: sort`,
        on: { click: () => this.sortBy(column.key) },
      });
      this.headers.set(column.key, button);
      header.appendChild(h("div", { role: "columnheader", class: `cell col-${column.key}` }, button));
    }
    this.spacer = h("div", { class: "drone-spacer" });
    this.viewport = h(
      "div",
      {
        class: "drone-viewport",
        role: "grid",
        tabIndex: 0,
        attrs: { "aria-label": "Drones", "aria-rowcount": "0" },
        on: { scroll: () => this.render(), keydown: (e) => this.onKey(e) },
      },
      this.spacer,
    );
    this.element = h(
      "section",
      { class: "drone-list", attrs: { "aria-label": "Fleet list" } },
      h("div", { class: "list-tools" }, this.filterInput, this.stateSelect, this.count),
      header,
      this.viewport,
    );
    this.updateSortIndicators();
  }

  get selected(): string | null {
    return this.selectedId;
  }

  select(id: string | null, scroll = true): void {
    this.selectedId = id;
    if (scroll && id !== null) this.scrollTo(id);
    this.render();
  }

  invalidate(): void {
    this.dirty = true;
    this.refresh();
  }

  /** Recompute and redraw if the fleet changed; the page calls this a few times a second. */
  refresh(now: number = Date.now()): void {
    if (!this.dirty && this.store.version === this.renderedVersion) {
      this.render(now);
      return;
    }
    this.dirty = false;
    this.renderedVersion = this.store.version;
    this.rows = this.compute(now);
    this.spacer.style.height = `${this.rows.length * ROW_HEIGHT}px`;
    this.viewport.setAttribute("aria-rowcount", String(this.rows.length));
    setText(this.count, `${this.rows.length} of ${this.store.drones.size}`);
    this.render(now);
  }

  /** The ids in the order shown (for the fleet-wide actions and the tests). */
  visibleIds(): string[] {
    return this.rows.map((r) => r.id);
  }

  private compute(now: number): DroneView[] {
    const text = this.filterInput.value.trim().toLowerCase();
    const state = this.stateSelect.value;
    const column = COLUMNS.find((c) => c.key === this.sortKey)!;
    const rows = [...this.store.drones.values()].filter(
      (v) =>
        (state === "" || v.state === state) &&
        (text === "" ||
          v.id.toLowerCase().includes(text) ||
          v.state.includes(text) ||
          (v.mission ?? "").toLowerCase().includes(text)),
    );
    const sign = this.ascending ? 1 : -1;
    rows.sort((a, b) => {
      const x = column.sortValue(a, now);
      const y = column.sortValue(b, now);
      const order = x < y ? -1 : x > y ? 1 : 0;
      return order !== 0 ? sign * order : a.id < b.id ? -1 : a.id > b.id ? 1 : 0;
    });
    return rows;
  }

  private render(now: number = Date.now()): void {
    const height = this.viewport.clientHeight || ROW_HEIGHT * 10;
    const first = Math.max(0, Math.floor(this.viewport.scrollTop / ROW_HEIGHT) - OVERSCAN);
    const last = Math.min(this.rows.length, Math.ceil((this.viewport.scrollTop + height) / ROW_HEIGHT) + OVERSCAN);
    const needed = last - first;
    while (this.rowPool.length < needed) {
      const row = h("div", { class: "drone-row", role: "row", on: { click: () => this.clicked(row) } });
      for (const column of COLUMNS) row.appendChild(h("div", { class: `cell col-${column.key}`, role: "gridcell" }));
      this.rowPool.push(row);
      this.viewport.appendChild(row);
    }
    let activeRow: string | null = null;
    for (let i = 0; i < this.rowPool.length; i += 1) {
      const row = this.rowPool[i]!;
      const view = i < needed ? this.rows[first + i] : undefined;
      if (view === undefined) {
        row.hidden = true;
        continue;
      }
      row.hidden = false;
      row.style.transform = `translateY(${(first + i) * ROW_HEIGHT}px)`;
      row.dataset.drone = view.id;
      row.id = `drone-row-${view.id}`;
      const selected = view.id === this.selectedId;
      if (selected) activeRow = row.id;
      row.setAttribute("aria-selected", String(selected));
      row.setAttribute("aria-rowindex", String(first + i + 1));
      const stale = view.receivedAtMs === null || now - view.receivedAtMs > this.options.staleAfterMs;
      row.className = `drone-row${selected ? " selected" : ""}${stale ? " stale" : ""}`;
      COLUMNS.forEach((column, c) => {
        const cell = row.children[c] as HTMLElement;
        setText(cell, column.text(view, now));
        if (column.key === "state") cell.className = `cell col-state state-badge state-${view.state}`;
      });
    }
    if (activeRow !== null) this.viewport.setAttribute("aria-activedescendant", activeRow);
    else this.viewport.removeAttribute("aria-activedescendant");
  }

  private clicked(row: HTMLElement): void {
    const id = row.dataset.drone;
    if (id !== undefined) this.options.onSelect(id);
  }

  private onKey(event: KeyboardEvent): void {
    if (this.rows.length === 0) return;
    const index = this.rows.findIndex((r) => r.id === this.selectedId);
    let next: number | null = null;
    if (event.key === "ArrowDown") next = index < 0 ? 0 : Math.min(this.rows.length - 1, index + 1);
    else if (event.key === "ArrowUp") next = index < 0 ? 0 : Math.max(0, index - 1);
    else if (event.key === "Home") next = 0;
    else if (event.key === "End") next = this.rows.length - 1;
    else if (event.key === "Escape") {
      this.options.onSelect(null);
      return;
    }
    if (next === null) return;
    event.preventDefault();
    this.options.onSelect(this.rows[next]!.id);
  }

  private scrollTo(id: string): void {
    const index = this.rows.findIndex((r) => r.id === id);
    if (index < 0) return;
    const top = index * ROW_HEIGHT;
    const view = this.viewport;
    if (top < view.scrollTop) view.scrollTop = top;
    else if (top + ROW_HEIGHT > view.scrollTop + view.clientHeight) view.scrollTop = top + ROW_HEIGHT - view.clientHeight;
  }

  private sortBy(key: SortKey): void {
    this.ascending = key === this.sortKey ? !this.ascending : true;
    this.sortKey = key;
    this.updateSortIndicators();
    this.invalidate();
  }

  private updateSortIndicators(): void {
    for (const [key, button] of this.headers) {
      const active = key === this.sortKey;
      const sort = active ? (this.ascending ? "ascending" : "descending") : "none";
      button.parentElement?.setAttribute("aria-sort", sort);
      button.dataset.sort = sort;
    }
  }
}
