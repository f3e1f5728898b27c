/** How numbers read on the page: units always written, unknown values as an en dash. */
import type { DroneState } from "../generated/protocol";

export const MISSING = "–";

function finite(value: number | null | undefined): value is number {
  return typeof value === "number" && Number.isFinite(value);
}

export function metres(value: number | null | undefined, digits = 1): string {
  return finite(value) ? `${value.toFixed(digits)} m` : MISSING;
}

export function speed(value: number | null | undefined): string {
  return finite(value) ? `${value.toFixed(1)} m/s` : MISSING;
}

export function degrees(value: number | null | undefined, digits = 0): string {
  return finite(value) ? `${(((value % 360) + 360) % 360).toFixed(digits)}°` : MISSING;
}

/** Battery fraction 0–1 as a percentage. */
export function percent(fraction: number | null | undefined): string {
  return finite(fraction) ? `${Math.round(fraction * 100)} %` : MISSING;
}

export function volts(value: number | null | undefined): string {
  return finite(value) ? `${value.toFixed(2)} V` : MISSING;
}

/** "0.4 s", "12 s", "3 min", "2 h": how long ago something was heard. */
export function age(ms: number | null): string {
  if (ms === null || !Number.isFinite(ms)) return MISSING;
  const s = Math.max(0, ms) / 1000;
  if (s < 10) return `${s.toFixed(1)} s`;
  if (s < 120) return `${Math.round(s)} s`;
  if (s < 7200) return `${Math.round(s / 60)} min`;
  return `${Math.round(s / 3600)} h`;
}

export const STATE_TEXT: Record<DroneState, string> = {
  unknown: "unknown",
  error: "error",
  manual: "manual",
  active: "active",
  hold: "hold",
  ready: "ready",
};

/** "return_to_launch" → "return to launch". */
export function words(code: string): string {
  return code.replaceAll("_", " ");
}

export function sensorValue(value: unknown): string {
  if (typeof value === "number") return Number.isInteger(value) ? String(value) : value.toFixed(2);
  if (typeof value === "string") return value;
  return JSON.stringify(value);
}
