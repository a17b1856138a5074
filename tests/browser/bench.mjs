// The benchmark report renders: every plot an SVG with its series drawn,
// every table filled, nothing logged as an error.
import { pathToFileURL } from "node:url";
import assert from "node:assert/strict";

export async function testBench(browser, html, shot) {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  await page.goto(pathToFileURL(html).href);
  const svgs = await page.$$eval("figure svg", (s) =>
    s.map((svg) => ({
      width: svg.getBoundingClientRect().width,
      marks: svg.querySelectorAll("polyline, circle").length,
    })),
  );
  assert.ok(svgs.length >= 4, `plots: ${svgs.length}`);
  for (const s of svgs) {
    assert.ok(s.width > 300 && s.marks > 0, JSON.stringify(s));
  }
  const rows = await page.$$eval("table tbody tr", (r) => r.length);
  assert.ok(rows > 10, `table rows: ${rows}`);
  assert.deepEqual(errors, []);
  await page.screenshot({ path: shot, fullPage: true });
  await page.close();
}
