/**
 * Confirmation before a dangerous action (take off, disarm in the air, go to, return all ...):
 * a modal <dialog> that names what will happen. Escape or "Cancel" refuses; the focus starts on
 * "Cancel" so that a stray Enter never confirms.
 */
import { h } from "./dom";

export interface ConfirmOptions {
  title: string;
  body: Node | string;
  confirmLabel: string;
  /** Red confirm button (disarm in the air, return all). */
  danger?: boolean;
}

export function confirmAction(options: ConfirmOptions): Promise<boolean> {
  return new Promise((resolve) => {
    const cancel = h("button", { type: "button", class: "button", text: "Cancel" });
    const confirm = h("button", {
      type: "button",
      class: options.danger ? "button danger" : "button primary",
      text: options.confirmLabel,
      dataset: { confirm: "" },
    });
    const dialog = h(
      "dialog",
      { class: "confirm-dialog", attrs: { "aria-labelledby": "confirm-title" } },
      h("h2", { id: "confirm-title", text: options.title }),
      h("div", { class: "confirm-body" }, options.body),
      h("div", { class: "confirm-actions" }, cancel, confirm),
    );
    let answered = false;
    const finish = (answer: boolean): void => {
      if (answered) return;
      answered = true;
      dialog.close();
      dialog.remove();
      resolve(answer);
    };
    cancel.addEventListener("click", () => finish(false));
    confirm.addEventListener("click", () => finish(true));
    dialog.addEventListener("cancel", (event) => {
      event.preventDefault();
      finish(false);
    });
    document.body.appendChild(dialog);
    dialog.showModal();
    cancel.focus();
  });
}
