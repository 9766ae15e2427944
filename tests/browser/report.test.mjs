// The batch report (rhecs batch report DIR) in a real browser: the page opens with no console
// line, and a click on a column's header sorts the summary by it, as numbers, and a second
// click the other way.
import assert from "node:assert/strict";
import path from "node:path";
import { test } from "node:test";
import { pathToFileURL } from "node:url";

import { newPage, openBrowser, runRhecs, tempDir } from "./harness.mjs";

test("the report's summary sorts by the column clicked, as numbers, both ways", async () => {
  const out = tempDir();
  const batch = await runRhecs(["batch", "tests/browser/report_batch.yaml", "--output", out, "--jobs", "2", "--quiet"]).exited;
  assert.equal(batch.code, 0, batch.stderr);
  const report = await runRhecs(["batch", "report", out]).exited;
  assert.equal(report.code, 0, report.stderr);
  const browser = await openBrowser();
  try {
    const { page, consoleLines } = await newPage(browser);
    await page.goto(pathToFileURL(path.join(out, "report.html")).href);
    const headers = await page.$$eval("#summary thead th", (ths) => ths.map((th) => th.textContent));
    const column = headers.indexOf("check.rms_error.median");
    assert.ok(column >= 0, `a median column for the rms error: ${headers.join(", ")}`);
    const cells = () => page.$$eval(`#summary tbody tr td:nth-child(${column + 1})`, (tds) => tds.map((td) => Number(td.textContent)));
    const before = await cells();
    assert.equal(before.length, 6, "a row per variant");
    const ascending = [...before].sort((a, b) => a - b);
    assert.notDeepEqual(before, ascending, "the rows do not start in that order (the test could not fail otherwise)");
    await page.click(`#summary thead th:nth-child(${column + 1})`);
    assert.deepEqual(await cells(), ascending, "one click: smallest first");
    await page.click(`#summary thead th:nth-child(${column + 1})`);
    assert.deepEqual(await cells(), [...ascending].reverse(), "a second click: largest first");
    // The cut-off sorts as numbers: 8 before 12 (as text, "12" < "8").
    const cutoff = headers.indexOf("cutoff_hz");
    assert.ok(cutoff >= 0, headers.join(", "));
    await page.click(`#summary thead th:nth-child(${cutoff + 1})`);
    const cutoffs = await page.$$eval(`#summary tbody tr td:nth-child(${cutoff + 1})`, (tds) => tds.map((td) => td.textContent));
    assert.deepEqual(cutoffs, ["8", "8", "8", "12", "12", "12"]);
    // Each row keeps its own cells when sorted.
    const rows = await page.$$eval("#summary tbody tr", (trs) => trs.map((tr) => Array.from(tr.cells, (c) => c.textContent).join("|")));
    assert.equal(new Set(rows).size, 6, "rows moved whole");
    assert.deepEqual(consoleLines, [], "the page logged nothing and threw nothing");
  } finally {
    await browser.close();
  }
});
