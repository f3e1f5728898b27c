/** The page header's "live" / "reconnecting" badge: what the operator may trust, at a glance. */
import type { LinkStatus } from "../api/live";
import { setText } from "./dom";

const LABELS: Record<LinkStatus["state"], string> = {
  connecting: "connecting",
  live: "live",
  degraded: "not live",
  reconnecting: "reconnecting",
  closed: "disconnected",
};

export class LinkBadge {
  private retryTimer: number | null = null;

  constructor(private readonly element: HTMLElement) {}

  show(status: LinkStatus): void {
    if (this.retryTimer !== null) window.clearInterval(this.retryTimer);
    this.retryTimer = null;
    this.element.dataset.state = status.state;
    this.element.className = `link-badge ${status.state}`;
    this.element.title = status.detail;
    const label = LABELS[status.state];
    if (status.state === "reconnecting" && status.retryInMs !== undefined) {
      const until = Date.now() + status.retryInMs;
      const tick = (): void => {
        const s = Math.max(0, Math.ceil((until - Date.now()) / 1000));
        setText(this.element, s > 0 ? `${label} in ${s} s` : `${label}…`);
      };
      tick();
      this.retryTimer = window.setInterval(tick, 500);
    } else {
      setText(this.element, label);
    }
  }
}
