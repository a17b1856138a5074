// demo.html in a real browser: it draws the plan, the horizon, the
// opponents' predicted positions and the plots, the slider moves all of them, and the console stays clean.
import { strict as assert } from "node:assert";
import { pathToFileURL } from "node:url";

export async function testDemo(browser, html, shot) {
  const page = await browser.newPage({ viewport: { width: 900, height: 1000 } });
  const errors = [];
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(pathToFileURL(html).href);
  await page.click("#play"); // pause: the test moves the slider itself
  const state = () => page.evaluate(() => ({
    plan: document.getElementById("plan")?.getAttribute("points") ?? "",
    horizon: document.getElementById("horizon")?.getAttribute("points") ?? "",
    cursor: document.querySelector("#plot-error .cursor").getAttribute("x1"),
    time: document.getElementById("time").textContent,
    series: document.querySelectorAll("svg .series").length,
    ticks: document.querySelectorAll("#plot-slack text").length,
    predicted: document.querySelectorAll("#field .predicted").length,
  }));
  await page.evaluate(() => { const s = document.getElementById("slider"); s.value = 0; s.dispatchEvent(new Event("input")); });
  const first = await state();
  assert.ok(first.plan.split(" ").length >= 2, "a plan is drawn at t = 0");
  assert.ok(first.horizon.split(" ").length >= 5, "a horizon is drawn at t = 0");
  assert.equal(first.series, 3, "three plots");
  assert.ok(first.ticks >= 5, "the plots have tick labels");
  await page.evaluate(() => { const s = document.getElementById("slider"); s.value = 40; s.dispatchEvent(new Event("input")); });
  const later = await state();
  assert.notEqual(later.plan, first.plan, "the plan changes with the slider");
  assert.notEqual(later.horizon, first.horizon, "the horizon changes with the slider");
  assert.notEqual(later.cursor, first.cursor, "the plots' cursor follows the slider");
  assert.ok(later.predicted >= 1, "the moving opponents' predicted positions are drawn");
  assert.equal(later.time, "t = 4.00 s");
  // A click on a plot seeks the slider.
  const box = await page.locator("#plot-compute").boundingBox();
  await page.mouse.click(box.x + box.width * 0.75, box.y + box.height / 2);
  const seeked = await page.evaluate(() => +document.getElementById("slider").value);
  assert.ok(seeked > 40, `a click at 3/4 of the plot seeks late (frame ${seeked})`);
  await page.screenshot({ path: shot, fullPage: true });
  assert.deepEqual(errors, [], "no console errors");
  await page.close();
  console.log(`demo.html: plan, horizon and plots follow the slider; screenshot ${shot}`);
}
