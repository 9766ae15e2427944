// What a watching page costs a run: the same pipeline (by default unpaced: the simulated clock,
// as fast as it goes) served with --view, with no page open ("closed") and with the page open in headless
// chromium ("open"), alternately, PAIRS times. Each figure is the run's frames over a window of
// WINDOW s once it has settled (the view's /state counts them), so that the browser's start-up
// is not in it.
//   node tests/browser/view_speed.mjs [PIPELINE] [PAIRS] [RATE] [WINDOW] [rhecs run options...]
// (default pipelines/sim_track.yaml, 5 pairs, the page's own cap on its updates, 4 s; RATE N caps
// them at N/s, 0 leaves them at the display's rate, "default" the page's own; the options after
// are the run's, e.g. --set run.clock=realtime). Chromium is started on the address as a
// person would open it, with no test driver attached: playwright's DevTools session is sent
// every WebSocket frame the page receives, which costs the browser more than the page does.
import { spawn } from "node:child_process";

import { chromiumFlags, chromiumPath, runRhecs, tempDir } from "./harness.mjs";

const [pipeline = "pipelines/sim_track.yaml", pairs = "5", rateArg = "default", windowS = "4", ...runOptions] = process.argv.slice(2);
const rate = rateArg === "default" ? undefined : rateArg;
const sleep = (s) => new Promise((r) => setTimeout(r, s * 1000));

async function state(url) {
  return (await fetch(url + "state")).json();
}

/// Frames/s over the window, and the page's updates/s over it.
async function once(open) {
  const run = runRhecs(["run", pipeline, "--frames", "0", "--quiet", "--view", ...runOptions]);
  const url = await run.urlSeen;
  let browser;
  if (open) {
    const page = rate === undefined ? url : `${url}?rate=${rate}`;
    browser = spawn(chromiumPath, ["--headless", ...chromiumFlags, "--window-size=1400,1000", `--user-data-dir=${tempDir()}`, page],
                    { stdio: "ignore" });
  }
  await sleep(open ? 4 : 2);  // chromium started and the page settled; the run warm
  const s0 = await state(url), t0 = performance.now();
  await sleep(Number(windowS));
  const s1 = await state(url), dt = (performance.now() - t0) / 1000;
  if (browser) browser.kill();
  run.child.kill("SIGINT");
  const exit = await run.exited;
  if (exit.code !== 130) throw new Error(`${pipeline}: exit ${exit.code}\n${exit.stderr}`);
  return { fps: (s1.frames_done - s0.frames_done) / dt, updates_per_s: (s1.view_updates - s0.view_updates) / dt };
}

const ratios = [];
const cap = rate === undefined ? "its default" : rate === "0" ? "the display's rate" : rate + "/s";
console.log(`${[pipeline, ...runOptions].join(" ")}, ${windowS} s windows; the page's updates capped at ${cap}`);
console.log("pair  closed frames/s  open frames/s  open/closed  page updates/s");
for (let k = 0; k < Number(pairs); ++k) {
  const closed = await once(false), open = await once(true);
  ratios.push(open.fps / closed.fps);
  console.log(`${String(k).padStart(4)}  ${closed.fps.toFixed(0).padStart(15)}  ${open.fps.toFixed(0).padStart(13)}  ` +
              `${(open.fps / closed.fps).toFixed(3).padStart(11)}  ${open.updates_per_s.toFixed(1).padStart(14)}`);
}
ratios.sort((a, b) => a - b);
console.log(`median open/closed ${ratios[Math.floor(ratios.length / 2)].toFixed(3)} (range ${ratios[0].toFixed(3)}-${ratios[ratios.length - 1].toFixed(3)})`);
