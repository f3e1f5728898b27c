/**
 * Colours of the map's symbols, read from the style sheet's custom properties (--state-ready,
 * --trail ...) so that the list's badges and the map's markers share one definition.
 */
import { DRONE_STATES, type DroneState } from "../generated/protocol";

export interface Palette {
  state: Record<DroneState, string>;
  stale: string;
  outline: string;
  selected: string;
  trail: string;
  trailSelected: string;
  target: string;
  home: string;
  ground: string;
  label: string;
  labelHalo: string;
}

export function readPalette(element: Element = document.documentElement): Palette {
  const style = getComputedStyle(element);
  const get = (name: string, fallback: string): string => style.getPropertyValue(name).trim() || fallback;
  const state = {} as Record<DroneState, string>;
  for (const s of DRONE_STATES) state[s] = get(`--state-${s}`, "#888");
  return {
    state,
    stale: get("--state-stale", "#9aa0a6"),
    outline: get("--marker-outline", "#1b1f24"),
    selected: get("--selected", "#1a73e8"),
    trail: get("--trail", "rgba(30, 60, 120, 0.45)"),
    trailSelected: get("--trail-selected", "rgba(26, 115, 232, 0.9)"),
    target: get("--target", "#d93025"),
    home: get("--home", "#3c4043"),
    ground: get("--ground", "#7b1fa2"),
    label: get("--label", "#1b1f24"),
    labelHalo: get("--label-halo", "rgba(255, 255, 255, 0.85)"),
  };
}
