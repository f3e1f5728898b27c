/**
 * The one entry module of every page: the shared styles, then the page Django names in
 * <body data-page>, loaded on demand so that each page carries only its own code. A page is a
 * module exporting `mount(config)`; the mission pages and the block editor join this table.
 */
import "./styles/base.css";
import { readConfig, type PageConfig } from "./config";

type Mount = (config: PageConfig) => void | Promise<void>;

const PAGES: Record<string, () => Promise<{ mount: Mount }>> = {
  fleet: () => import("./pages/fleet"),
};

async function start(): Promise<void> {
  const name = document.body.dataset.page ?? "";
  const load = PAGES[name];
  if (load === undefined) return; // a page without script (the login page)
  const page = await load();
  await page.mount(readConfig());
}

void start();
