// The live view (rhecs run --view) in a real browser: Debian's headless chromium opens the page
// of a running pick and place; its frames advance, the features it draws on a frame are those
// the run wrote for that frame (io.feature_log, an independent record), pause and step hold and
// move it by one frame, and its stop button ends the run with the safe stop and exit 130.
import assert from "node:assert/strict";
import { mkdirSync, readFileSync } from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { artifactDir, newPage, openBrowser, parseCsv, runRhecs, tempDir, until } from "./harness.mjs";

test("the live view shows a running pick and place, its overlay is the run's features, and its stop is the safe stop", async () => {
  const dir = tempDir();
  const features_csv = path.join(dir, "features.csv");
  const run = runRhecs(["run", "tests/browser/view_pick_place.yaml", "--view", "--set", `stages.log.params.csv=${features_csv}`]);
  const url = await run.urlSeen;
  assert.match(url, /^http:\/\/127\.0\.0\.1:\d+\/$/, "loopback by default, a free port, no token");
  const browser = await openBrowser();
  try {
    const { page, consoleLines } = await newPage(browser);
    await page.goto(url);
    assert.match(await page.title(), /view_pick_place/);
    const drawn = () => page.evaluate(() => window.rhecs.drawnFrame);
    // Frames advance.
    const first = await until(drawn, "a first frame drawn");
    await until(async () => (await drawn()) > first + 5, "frames to advance");
    await until(() => page.evaluate(() => window.rhecs.updates >= 3), "three updates drawn");

    // Paused: the run holds, and the page comes to show the frame it holds at.
    await page.click("#pause");
    await until(async () => (await page.textContent("#run-state")) === "paused", "the page to show paused");
    const held = await until(async () => {
      const state = await (await fetch(url + "state")).json();
      return state.paused && state.frame !== undefined && (await drawn()) === state.frame ? state.frame : null;
    }, "the held frame drawn");
    await new Promise((r) => setTimeout(r, 300));
    assert.equal(await drawn(), held, "a paused run's frame does not change");

    // The overlay of that frame: every mark at the run's own figures for it.
    const marks = await page.$$eval("g.feature", (gs) => gs.map((g) => ({
      name: g.dataset.name, view: Number(g.dataset.view), u: Number(g.dataset.u), v: Number(g.dataset.v),
      frame: Number(g.dataset.frame), cx: Number(g.querySelector("circle").getAttribute("cx")),
      cy: Number(g.querySelector("circle").getAttribute("cy")), label: g.querySelector("text").textContent })));
    assert.ok(marks.length >= 4, `${marks.length} feature marks drawn`);
    for (const m of marks) {
      assert.equal(m.frame, held);
      assert.equal(m.label, m.name);
      assert.ok(Math.abs(m.cx - (m.u + 0.5)) < 1e-9 && Math.abs(m.cy - (m.v + 0.5)) < 1e-9, "drawn at the pixel's centre");
    }
    assert.ok(await page.$$eval("#view-0 canvas, #view-1 canvas", (cs) => cs.every((c) => c.width > 0)));

    // One step: exactly one more frame.
    await page.click("#step");
    await until(async () => (await drawn()) === held + 1, "the step's frame drawn");
    await new Promise((r) => setTimeout(r, 300));
    assert.equal(await drawn(), held + 1, "a step runs one frame");

    mkdirSync(artifactDir, { recursive: true });
    await page.screenshot({ path: path.join(artifactDir, "live_view.png"), fullPage: true });
    // The stage table and the image error's plot are there.
    const stages = await page.$$eval("#stages tbody tr td:first-child", (tds) => tds.map((t) => t.textContent));
    assert.ok(stages.includes("cameras") && stages.includes("control"), stages.join(","));
    const imageError = await page.evaluate(() => (window.rhecs.series.get("image error") || { points: [] }).points.length);
    assert.ok(imageError > 0, "image error points");

    // Stop: the same safe stop as Ctrl-C, exit 130, its outcome the last line.
    await page.click("#stop");
    const exit = await run.exited;
    assert.equal(exit.code, 130, exit.stderr);
    const lines = exit.stderr.trim().split("\n");
    assert.match(lines[lines.length - 1], /^rhecs: stopped from the live view after \d+ frames; devices stopped safely$/);
    await until(() => page.evaluate(() => window.rhecs.ended), "the page to see the run end");
    assert.deepEqual(consoleLines, [], "the page logged nothing and threw nothing");

    // The run's own record of the held frame: the same features at the same pixels.
    const rows = parseCsv(readFileSync(features_csv, "utf8")).filter((r) => Number(r.frame) === held);
    let compared = 0;
    for (const row of rows)
      for (const view of [0, 1]) {
        const k = view + 1;
        const m = marks.find((x) => x.name === row.feature && x.view === view);
        if (row[`valid${k}`] !== "1") {
          assert.equal(m, undefined, `${row.feature} is not found in camera ${k}, and not drawn there`);
          continue;
        }
        assert.ok(m, `${row.feature} in camera ${k} is drawn`);
        assert.equal(m.u, Number(row[`u${k}_px`]), `${row.feature} u in camera ${k}`);
        assert.equal(m.v, Number(row[`v${k}_px`]), `${row.feature} v in camera ${k}`);
        ++compared;
      }
    assert.equal(compared, marks.length, "every mark drawn is one the run recorded");
  } finally {
    await browser.close();
    run.child.kill("SIGKILL");
  }
});
