/**
 * The front-end build: one entry module (src/main.ts) that mounts the page Django names, written
 * to dist/ with content-hashed file names and a manifest (dist/.vite/manifest.json) from which
 * Django's templates emit the <script> and <link> tags (webapp/pages/assets.py). Django serves
 * dist/ under STATIC_URL; nothing is loaded from another host.
 */
import { defineConfig } from "vitest/config";

export default defineConfig({
  base: "/static/",
  publicDir: "public",
  build: {
    outDir: "dist",
    emptyOutDir: true,
    manifest: true,
    target: "es2022",
    sourcemap: true,
    assetsDir: "assets",
    rolldownOptions: {
      input: "src/main.ts",
    },
  },
  test: {
    include: ["src/**/*.test.ts"],
    environment: "node",
  },
});
