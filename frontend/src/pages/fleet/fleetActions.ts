/**
 * "Return all" and "Hold all" for the whole fleet (operators): after a confirmation that names
 * the drones, one command to each, and a result card listing every drone with its outcome — the
 * API's refusal in words, or the drone's statuses as they come.
 *
 * Which drones: Return goes to every drone that is not on the ground and ready (a timed-out
 * drone included: return is the one command the ground always accepts); Hold (cancel, which
 * stops and holds position) to every drone executing something. The others are listed as not
 * sent, with why.
 */
import type { RestClient } from "../../api/rest";
import { buildCommand, type CommandTracker, sendTracked } from "../../fleet/commands";
import type { DroneView, FleetStore } from "../../fleet/store";
import { confirmAction } from "../../ui/dialog";
import { h, replaceChildren } from "../../ui/dom";

interface FleetAction {
  name: string;
  cmd: "return" | "cancel";
  verb: string;
  /** Null: send; else why the drone is left alone. */
  skip(view: DroneView): string | null;
  warning: string;
}

const ACTIONS: FleetAction[] = [
  {
    name: "Return all",
    cmd: "return",
    verb: "return to launch",
    skip: (v) => (v.state === "ready" ? "on the ground" : null),
    warning: "Each drone climbs to its return altitude, flies home and lands. Missions they fly end.",
  },
  {
    name: "Hold all",
    cmd: "cancel",
    verb: "stop and hold position",
    skip: (v) => (v.state === "active" ? null : `nothing to stop (${v.state})`),
    warning: "Each drone stops what it is doing and hovers where it is.",
  },
];

export class FleetActions {
  readonly toolbar: HTMLElement;
  readonly card: HTMLElement;
  private readonly cardTitle = h("h2", { class: "card-title" });
  private readonly cardList = h("ul", { class: "fleet-results" });

  constructor(
    private readonly store: FleetStore,
    private readonly rest: RestClient,
    private readonly tracker: CommandTracker,
  ) {
    this.toolbar = h(
      "div",
      { class: "fleet-actions", role: "group", attrs: { "aria-label": "Whole fleet" } },
      ...ACTIONS.map((action) =>
        h("button", {
          type: "button",
          class: action.cmd === "return" ? "button warning" : "button",
          text: action.name,
          dataset: { fleetAction: action.cmd },
          on: { click: () => void this.run(action) },
        }),
      ),
    );
    this.card = h(
      "section",
      { class: "fleet-card", hidden: true, attrs: { "aria-label": "Fleet command results", "aria-live": "polite" } },
      h(
        "header",
        { class: "card-header" },
        this.cardTitle,
        h("button", { type: "button", class: "button small", text: "Close", on: { click: () => (this.card.hidden = true) } }),
      ),
      this.cardList,
    );
  }

  private async run(action: FleetAction): Promise<void> {
    const drones = [...this.store.drones.values()].sort((a, b) => (a.id < b.id ? -1 : 1));
    const chosen = drones.filter((v) => action.skip(v) === null);
    const skipped = drones.filter((v) => action.skip(v) !== null);
    if (chosen.length === 0) {
      this.show(action, [], skipped);
      return;
    }
    const names = chosen.map((v) => v.id);
    const ok = await confirmAction({
      title: `${action.name}: ${chosen.length} drone${chosen.length === 1 ? "" : "s"}?`,
      body: h(
        "div",
        {},
        h("p", { text: `${names.slice(0, 12).join(", ")}${names.length > 12 ? ` and ${names.length - 12} more` : ""} will ${action.verb}.` }),
        h("p", { text: action.warning }),
        skipped.length > 0 ? h("p", { class: "muted", text: `Not sent to ${skipped.length}: ${skipped.map((v) => v.id).slice(0, 12).join(", ")}.` }) : null,
      ),
      confirmLabel: action.name,
      danger: action.cmd === "return",
    });
    if (!ok) return;
    this.show(action, chosen, skipped);
  }

  private show(action: FleetAction, chosen: DroneView[], skipped: DroneView[]): void {
    this.cardTitle.textContent = `${action.name}: sent to ${chosen.length}, not to ${skipped.length}`;
    const rows = chosen.map((view) => {
      const outcome = h("span", { class: "command-result pending", text: "Sending…" });
      void sendTracked(this.rest, this.tracker, view.id, buildCommand(action.cmd), (progress) => {
        outcome.textContent = progress.text;
        outcome.className = `command-result ${progress.level}`;
      });
      return h("li", { dataset: { drone: view.id } }, h("span", { class: "result-drone", text: view.id }), outcome);
    });
    const left = skipped.map((view) =>
      h(
        "li",
        { dataset: { drone: view.id } },
        h("span", { class: "result-drone", text: view.id }),
        h("span", { class: "command-result muted", text: `Not sent: ${action.skip(view)}` }),
      ),
    );
    replaceChildren(this.cardList, ...rows, ...left);
    this.card.hidden = false;
  }
}
