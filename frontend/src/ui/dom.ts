/** A small element builder, so components read as the markup they make. */

type Child = Node | string | number | null | undefined | false;

export interface Attributes {
  class?: string;
  text?: string;
  title?: string;
  id?: string;
  type?: string;
  role?: string;
  hidden?: boolean;
  disabled?: boolean;
  tabIndex?: number;
  dataset?: Record<string, string>;
  /** aria-* and other plain attributes. */
  attrs?: Record<string, string>;
  on?: Partial<{ [K in keyof HTMLElementEventMap]: (event: HTMLElementEventMap[K]) => void }>;
}

export function h<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attributes: Attributes = {},
  ...children: Child[]
): HTMLElementTagNameMap[K] {
  const element = document.createElement(tag);
  const { class: className, text, dataset, attrs, on, hidden, disabled, ...props } = attributes;
  if (className !== undefined) element.className = className;
  if (text !== undefined) element.textContent = text;
  if (hidden !== undefined) element.hidden = hidden;
  if (disabled !== undefined) (element as HTMLButtonElement).disabled = disabled;
  for (const [key, value] of Object.entries(props)) {
    if (value !== undefined) element.setAttribute(key === "tabIndex" ? "tabindex" : key, String(value));
  }
  for (const [key, value] of Object.entries(dataset ?? {})) element.dataset[key] = value;
  for (const [key, value] of Object.entries(attrs ?? {})) element.setAttribute(key, value);
  for (const [name, handler] of Object.entries(on ?? {})) {
    element.addEventListener(name, handler as EventListener);
  }
  append(element, ...children);
  return element;
}

export function append(parent: Node, ...children: Child[]): void {
  for (const child of children) {
    if (child === null || child === undefined || child === false) continue;
    parent.appendChild(typeof child === "object" ? child : document.createTextNode(String(child)));
  }
}

/** Replace the children of `parent`. */
export function replaceChildren(parent: Element, ...children: Child[]): void {
  parent.replaceChildren();
  append(parent, ...children);
}

/** Set text only when it changed: the panels refresh often, and most values do not move. */
export function setText(element: Element, text: string): void {
  if (element.textContent !== text) element.textContent = text;
}
