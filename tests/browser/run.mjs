// Browser tests: `node run.mjs DEMO_HTML SIDESTEP_BIN OUT_DIR [BENCH_HTML]`.
// Uses the system Chromium (CHROMIUM, or /usr/bin/chromium); downloads nothing.
import { chromium } from "playwright-core";
import { mkdirSync } from "node:fs";
import { join } from "node:path";
import { testDemo } from "./demo.mjs";

const [html, bin, out = "browser-out", bench] = process.argv.slice(2);
mkdirSync(out, { recursive: true });
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox"],
});
try {
  await testDemo(browser, html, join(out, "demo.png"));
  if (bin) {
    const { testView } = await import("./view.mjs");
    await testView(browser, bin, join(out, "view.png"));
  }
  if (bench) {
    const { testBench } = await import("./bench.mjs");
    await testBench(browser, bench, join(out, "bench.png"));
  }
} finally {
  await browser.close();
}
console.log("browser tests passed");
