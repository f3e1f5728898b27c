/**
 * Commands for the selected drone (operators and admins): arm, disarm, take off, land, return,
 * hold (cancel), go to a point picked on the map, move and turn. Parameters are checked against
 * the protocol's bounds before sending; take off, go to and disarm in the air ask first. Next to
 * each control its outcome appears in words: the API's refusal (400, 409 ...) or the drone's
 * statuses as they arrive (started, finished, failed and why).
 *
 * Altitudes are asked above home, as an operator thinks of them; go-to's protocol altitude is
 * above mean sea level, so it is converted with the drone's home and both are shown.
 */
import type { RestClient } from "../../api/rest";
import type { CommandName } from "../../generated/protocol";
import {
  buildCommand,
  type CommandTracker,
  InvalidCommand,
  type Params,
  type Progress,
  sendTracked,
} from "../../fleet/commands";
import * as fmt from "../../fleet/format";
import type { DroneView, FleetStore } from "../../fleet/store";
import { distanceM, formatLatLon, isValidLatLon, type LatLon } from "../../geo";
import { confirmAction } from "../../ui/dialog";
import { h, setText } from "../../ui/dom";

/** The map, as the go-to form uses it. */
export interface MapPicker {
  /** Call `onPick` with the next point clicked on the map (Escape gives up). */
  pick(onPick: (point: LatLon) => void, onCancel: () => void): void;
  cancel(): void;
  preview(point: LatLon | null): void;
}

const DEFAULT_TAKEOFF_M = 5;
const DEFAULT_GOTO_M = 10;
/** How long take-off waits for the arm it sends first. */
const ARM_ANSWER_MS = 15_000;
/** How long take-off waits for its end before it stops following it (the climb). */
const TAKEOFF_ANSWER_MS = 180_000;

interface NumberField {
  input: HTMLInputElement;
  label: string;
}

function numberField(label: string, name: string, options: { value?: string; placeholder?: string; step?: string } = {}): NumberField {
  const input = h("input", {
    type: "number",
    class: "input number",
    attrs: {
      name,
      "aria-label": label,
      step: options.step ?? "any",
      ...(options.placeholder ? { placeholder: options.placeholder } : {}),
    },
  });
  if (options.value !== undefined) input.value = options.value;
  return { input, label };
}

/** The field's number, null when empty, NaN when not a number. */
function read(field: NumberField): number | null {
  const text = field.input.value.trim();
  return text === "" ? null : Number(text);
}

function isAirborne(view: DroneView): boolean {
  const t = view.telemetry;
  if (t === null) return true; // unknown: assume the worse case
  if (t.landed_state === "unknown") return t.armed;
  return t.landed_state !== "on_ground";
}

export class CommandPanel {
  readonly element: HTMLElement;
  private droneId: string | null = null;
  private readonly results = new Map<string, HTMLElement>();
  private readonly takeoffAlt = numberField("Take-off altitude above home (m)", "takeoff-alt", { value: String(DEFAULT_TAKEOFF_M) });
  private readonly gotoLat = numberField("Latitude (°)", "goto-lat", { placeholder: "pick on map" });
  private readonly gotoLon = numberField("Longitude (°)", "goto-lon", { placeholder: "pick on map" });
  private readonly gotoAlt = numberField("Altitude above home (m)", "goto-alt", { value: String(DEFAULT_GOTO_M) });
  private readonly gotoSpeed = numberField("Speed (m/s)", "goto-speed", { placeholder: "default" });
  private readonly gotoYaw = numberField("Heading at target (°)", "goto-yaw", { placeholder: "keep" });
  private readonly faceTarget = h("input", { type: "checkbox", attrs: { name: "goto-face", "aria-label": "Face the target" } });
  private readonly gotoAmsl = h("span", { class: "hint", attrs: { "aria-live": "polite" } });
  private readonly pickButton: HTMLButtonElement;
  private readonly moveX = numberField("Right (m)", "move-x", { value: "0" });
  private readonly moveY = numberField("Forward (m)", "move-y", { value: "0" });
  private readonly moveZ = numberField("Up (m)", "move-z", { value: "0" });
  private readonly moveSpeed = numberField("Speed (m/s)", "move-speed", { placeholder: "default" });
  private readonly turnDeg = numberField("Turn by (°, clockwise)", "turn-deg", { value: "90" });
  private readonly title = h("h3", { text: "Command" });
  private picking = false;

  constructor(
    private readonly store: FleetStore,
    private readonly rest: RestClient,
    private readonly tracker: CommandTracker,
    private readonly picker: MapPicker,
  ) {
    this.pickButton = h("button", {
      type: "button",
      class: "button",
      text: "Pick on map",
      attrs: { "aria-pressed": "false" },
      dataset: { command: "pick" },
      on: { click: () => this.togglePick() },
    });
    for (const field of [this.gotoLat, this.gotoLon]) field.input.addEventListener("input", () => this.previewTyped());
    this.gotoAlt.input.addEventListener("input", () => this.refresh());
    const button = (cmd: string, label: string, action: () => void, extra = ""): HTMLButtonElement =>
      h("button", { type: "button", class: `button ${extra}`.trim(), text: label, dataset: { command: cmd }, on: { click: action } });
    this.element = h(
      "section",
      { class: "panel-section command-panel", attrs: { "aria-label": "Command panel" } },
      this.title,
      h(
        "div",
        { class: "command-row" },
        button("arm", "Arm", () => void this.simple("arm", "quick")),
        button("disarm", "Disarm", () => void this.disarm()),
        button("land", "Land", () => void this.simple("land", "quick")),
        button("return", "Return", () => void this.simple("return", "quick"), "warning"),
        button("cancel", "Hold", () => void this.simple("cancel", "quick"), "", ),
      ),
      this.result("quick"),
      h(
        "div",
        { class: "command-row" },
        h("label", { class: "field" }, "Take off to", this.takeoffAlt.input, "m"),
        button("takeoff", "Take off", () => void this.takeoff(), "primary"),
      ),
      this.result("takeoff"),
      h(
        "fieldset",
        { class: "command-group" },
        h("legend", { text: "Go to" }),
        h("div", { class: "command-row" }, this.pickButton, h("span", { class: "hint", text: "then click the map" })),
        h(
          "div",
          { class: "command-grid" },
          h("label", { class: "field" }, "Lat", this.gotoLat.input),
          h("label", { class: "field" }, "Lon", this.gotoLon.input),
          h("label", { class: "field" }, "Alt above home", this.gotoAlt.input, "m"),
          h("label", { class: "field" }, "Speed", this.gotoSpeed.input, "m/s"),
          h("label", { class: "field" }, "Heading", this.gotoYaw.input, "°"),
          h("label", { class: "field check" }, this.faceTarget, "face target"),
        ),
        h("div", { class: "command-row" }, this.gotoAmsl, button("goto", "Go", () => void this.goto(), "primary")),
        this.result("goto"),
      ),
      h(
        "fieldset",
        { class: "command-group" },
        h("legend", { text: "Move (relative to the heading)" }),
        h(
          "div",
          { class: "command-grid" },
          h("label", { class: "field" }, "Right", this.moveX.input, "m"),
          h("label", { class: "field" }, "Forward", this.moveY.input, "m"),
          h("label", { class: "field" }, "Up", this.moveZ.input, "m"),
          h("label", { class: "field" }, "Speed", this.moveSpeed.input, "m/s"),
        ),
        h("div", { class: "command-row end" }, button("move", "Move", () => void this.move())),
        this.result("move"),
      ),
      h(
        "div",
        { class: "command-row" },
        h("label", { class: "field" }, "Turn by", this.turnDeg.input, "°"),
        button("turn", "Turn", () => void this.turn()),
      ),
      this.result("turn"),
    );
  }

  setDrone(id: string | null): void {
    if (id === this.droneId) return;
    this.droneId = id;
    this.cancelPick();
    for (const field of [this.gotoLat, this.gotoLon]) field.input.value = "";
    this.picker.preview(null);
    for (const result of this.results.values()) this.report(result, null);
    setText(this.title, id === null ? "Command" : `Command ${id}`);
    this.refresh();
  }

  /** Keep the derived texts current (the AMSL altitude of the go-to). */
  refresh(): void {
    const view = this.view();
    const rel = read(this.gotoAlt);
    const home = view?.telemetry?.home ?? null;
    if (view === null) setText(this.gotoAmsl, "");
    else if (home === null) setText(this.gotoAmsl, "no home position yet");
    else if (rel === null || Number.isNaN(rel)) setText(this.gotoAmsl, "");
    else setText(this.gotoAmsl, `= ${fmt.metres(home.alt + rel, 1)} AMSL`);
  }

  private view(): DroneView | null {
    return this.droneId === null ? null : (this.store.get(this.droneId) ?? null);
  }

  private result(name: string): HTMLElement {
    const element = h("p", { class: "command-result", attrs: { "aria-live": "polite" }, dataset: { result: name } });
    this.results.set(name, element);
    return element;
  }

  private report(element: HTMLElement, progress: Progress | null): void {
    element.textContent = progress === null ? "" : progress.text;
    element.className = `command-result${progress === null ? "" : ` ${progress.level}`}`;
  }

  /**
   * Build, check and send; the outcome goes to the result line `resultName`, each line of it
   * prefixed by `prefix`. Resolves with the last status when `answerWithinMs` is given, else
   * once the command is sent (or refused).
   */
  private async send(
    cmd: CommandName,
    params: Params,
    resultName: string,
    labels: Record<string, string> = {},
    options: { prefix?: string; answerWithinMs?: number } = {},
  ): Promise<Progress> {
    const id = this.droneId;
    const result = this.results.get(resultName)!;
    const prefix = options.prefix ?? "";
    if (id === null) return { level: "error", text: "No drone selected", done: true };
    let body;
    try {
      body = buildCommand(cmd, params);
    } catch (error) {
      if (error instanceof InvalidCommand) {
        const text = Object.entries(error.fieldErrors).map(([f, m]) => `${labels[f] ?? f} ${m}`).join("; ");
        const refused: Progress = { level: "error", text: `Not sent: ${text}.`, done: true };
        this.report(result, refused);
        return refused;
      }
      throw error;
    }
    const sending = sendTracked(
      this.rest,
      this.tracker,
      id,
      body,
      (progress) => {
        if (this.droneId === id) this.report(result, { ...progress, text: prefix + progress.text });
      },
      options.answerWithinMs ?? 0,
    );
    return options.answerWithinMs === undefined ? { level: "pending", text: "", done: false } : sending;
  }

  private async simple(cmd: CommandName, resultName: string): Promise<void> {
    await this.send(cmd, {}, resultName);
  }

  private async disarm(): Promise<void> {
    const view = this.view();
    if (view !== null && isAirborne(view)) {
      const ok = await confirmAction({
        title: `Disarm ${view.id} in the air?`,
        body: `${view.id} is not on the ground (${fmt.words(view.telemetry?.landed_state ?? "unknown")}, ${fmt.metres(view.telemetry?.position.relative_alt)} above home). Disarming stops the motors: it will fall.`,
        confirmLabel: "Disarm in the air",
        danger: true,
      });
      if (!ok) return;
    }
    await this.simple("disarm", "quick");
  }

  private async takeoff(): Promise<void> {
    const view = this.view();
    if (view === null) return;
    const alt = read(this.takeoffAlt);
    // As ground stations do, take-off arms a disarmed drone first (autopilots disarm a drone left
    // armed on the ground after a few seconds, so "arm, then take off" often fails in practice).
    const disarmed = view.telemetry !== null && !view.telemetry.armed;
    const climb = `climb to ${alt === null ? "its default altitude" : fmt.metres(alt)} above home`;
    const ok = await confirmAction({
      title: `Take off ${view.id}?`,
      body: `${view.id} will ${disarmed ? `be armed, then ${climb}` : climb}. Check that the area around it is clear.`,
      confirmLabel: "Take off",
    });
    if (!ok) return;
    // One more try when the autopilot disarmed the drone between the arm and the take-off (a
    // slow link): the operator asked for a take-off, not for an arm.
    let arm = disarmed;
    for (let attempt = 0; attempt < 2; attempt += 1) {
      if (arm) {
        const armed = await this.send("arm", {}, "takeoff", {}, { prefix: "Arming: ", answerWithinMs: ARM_ANSWER_MS });
        if (armed.level !== "ok") return;
      }
      const outcome = await this.send("takeoff", { alt }, "takeoff", { alt: "altitude" }, { answerWithinMs: TAKEOFF_ANSWER_MS });
      if (outcome.text !== "Failed: disarmed") return;
      arm = true;
    }
  }

  private async goto(): Promise<void> {
    const view = this.view();
    const result = this.results.get("goto")!;
    if (view === null) return;
    const lat = read(this.gotoLat);
    const lon = read(this.gotoLon);
    const rel = read(this.gotoAlt);
    const home = view.telemetry?.home ?? null;
    if (lat === null || lon === null || !isValidLatLon(lat, lon)) {
      this.report(result, { level: "error", text: "Not sent: pick the target on the map, or type a latitude (±90) and longitude (±180).", done: true });
      return;
    }
    if (rel !== null && home === null) {
      this.report(result, { level: "error", text: "Not sent: the drone has no home position yet, so an altitude above home cannot be converted.", done: true });
      return;
    }
    const amsl = rel === null || home === null ? null : home.alt + rel;
    const speed = read(this.gotoSpeed);
    const yaw = this.faceTarget.checked ? null : read(this.gotoYaw);
    const position = view.telemetry?.position;
    const away = position === undefined ? "" : ` (${fmt.metres(distanceM(position, { lat, lon }), 0)} away)`;
    const altText = amsl === null ? "at its current altitude" : `at ${fmt.metres(rel)} above home (${fmt.metres(amsl)} AMSL)`;
    const ok = await confirmAction({
      title: `Send ${view.id} to the picked point?`,
      body: `${view.id} will fly to ${formatLatLon({ lat, lon })}${away} ${altText}, ${speed === null ? "at its default speed" : `at ${fmt.speed(speed)}`}, ${this.faceTarget.checked ? "facing the target" : yaw === null ? "keeping its heading" : `ending with heading ${fmt.degrees(yaw)}`}.`,
      confirmLabel: "Go",
    });
    if (!ok) return;
    const params: Params = { lat, lon };
    if (amsl !== null) params.alt = amsl;
    if (speed !== null) params.speed = speed;
    if (this.faceTarget.checked) params.yaw = null;
    else if (yaw !== null) params.yaw = yaw;
    await this.send("goto", params, "goto", { lat: "latitude", lon: "longitude", alt: "altitude", speed: "speed", yaw: "heading" });
  }

  private async move(): Promise<void> {
    const params: Params = { x: read(this.moveX), y: read(this.moveY), z: read(this.moveZ), speed: read(this.moveSpeed) };
    for (const key of Object.keys(params)) if (params[key] === null) delete params[key];
    await this.send("move", params, "move", { x: "right", y: "forward", z: "up", speed: "speed" });
  }

  private async turn(): Promise<void> {
    await this.send("turn", { deg: read(this.turnDeg) }, "turn", { deg: "angle" });
  }

  private togglePick(): void {
    if (this.picking) {
      this.cancelPick();
      return;
    }
    this.picking = true;
    this.pickButton.setAttribute("aria-pressed", "true");
    this.pickButton.classList.add("active");
    this.picker.pick(
      (point) => {
        this.gotoLat.input.value = point.lat.toFixed(7);
        this.gotoLon.input.value = point.lon.toFixed(7);
        this.picker.preview(point);
        this.endPick();
        this.report(this.results.get("goto")!, { level: "info", text: `Target ${formatLatLon(point)}: press Go to send it.`, done: false });
      },
      () => this.endPick(),
    );
  }

  private cancelPick(): void {
    if (this.picking) this.picker.cancel();
    this.endPick();
  }

  private endPick(): void {
    this.picking = false;
    this.pickButton.setAttribute("aria-pressed", "false");
    this.pickButton.classList.remove("active");
  }

  private previewTyped(): void {
    const lat = read(this.gotoLat);
    const lon = read(this.gotoLon);
    this.picker.preview(lat !== null && lon !== null && isValidLatLon(lat, lon) ? { lat, lon } : null);
  }
}
