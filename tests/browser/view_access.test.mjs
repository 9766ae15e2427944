// Who gets into the live view. Off 127.0.0.1 every request, the feed and the controls need the
// token printed at start: without it or with a wrong one, 403, and the run goes on. The controls
// also need their header, and a page of another site (its Origin) is refused, so that a web page
// the user happens to visit cannot steer a run on 127.0.0.1 either.
import assert from "node:assert/strict";
import http from "node:http";
import { test } from "node:test";

import { runRhecs, until } from "./harness.mjs";

/// A request's status and body (fetch refuses to send an Upgrade or Origin header of its own).
/// Each on a connection of its own: Node's default agent keeps sockets alive, and a refusal
/// closes its socket, so the next request on it could meet the close ("socket hang up").
function request(url, { method = "GET", headers = {} } = {}) {
  return new Promise((resolve, reject) => {
    const req = http.request(url, { method, headers, agent: false }, (res) => {
      let body = "";
      res.on("data", (c) => (body += c));
      res.on("end", () => resolve({ status: res.statusCode, body }));
    });
    req.on("upgrade", (res, socket) => (socket.destroy(), resolve({ status: res.statusCode, body: "" })));
    req.on("error", reject);
    req.end();
  });
}

const upgrade = { Connection: "Upgrade", Upgrade: "websocket", "Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==" };
const control = { "X-Rhecs-Control": "1" };

async function framesDone(base, token) {
  const r = await request(`${base}state?token=${token}`);
  assert.equal(r.status, 200, r.body);
  return JSON.parse(r.body).frames_done;
}

test("off the loopback address the view needs its token on every request, the feed and the controls", async () => {
  const run = runRhecs(["run", "pipelines/signal_filter.yaml", "--view", "0.0.0.0:0", "--set", "run.frames=0",
                        "--set", "run.clock=realtime", "--set", "run.rate_hz=50"]);
  try {
    const printed = await run.urlSeen;
    const m = /^http:\/\/0\.0\.0\.0:(\d+)\/\?token=([0-9a-f]{32})$/.exec(printed);
    assert.ok(m, `the address printed with a 128-bit token: ${printed}`);
    const base = `http://127.0.0.1:${m[1]}/`, token = m[2];
    const wrong = token.replace(/^./, (c) => (c === "0" ? "1" : "0"));
    assert.match(run.stderr(), /every request needs its token/);

    for (const [what, url, options] of [
      ["the page", base, {}],
      ["the state", `${base}state`, {}],
      ["the feed", `${base}ws`, { headers: upgrade }],
      ["stop", `${base}control/stop`, { method: "POST", headers: control }],
      ["pause", `${base}control/pause`, { method: "POST", headers: control }],
    ]) {
      assert.equal((await request(url, options)).status, 403, `${what} without a token`);
      const sep = url.includes("?") ? "&" : "?";
      assert.equal((await request(`${url}${sep}token=${wrong}`, options)).status, 403, `${what} with a wrong token`);
      assert.equal((await request(url, { ...options, headers: { ...options.headers, "X-Rhecs-Token": wrong } })).status, 403,
                   `${what} with a wrong token header`);
    }
    // The refused stop and pause did nothing: the run goes on.
    const before = await framesDone(base, token);
    await until(async () => (await framesDone(base, token)) > before + 10, "frames to go on after the refused controls");
    assert.equal(JSON.parse((await request(`${base}state?token=${token}`)).body).paused, false);

    // With the token: the page, the feed's handshake (101), the state.
    const page = await request(`${base}?token=${token}`);
    assert.equal(page.status, 200);
    assert.match(page.body, /<title>signal_filter · rhecs live view<\/title>/);
    assert.equal((await request(`${base}ws?token=${token}`, { headers: upgrade })).status, 101);
    assert.equal((await request(base, { headers: { "X-Rhecs-Token": token } })).status, 200, "the token as a header");

    // A control with the token, but without its header or from another site's page: 403.
    assert.equal((await request(`${base}control/pause?token=${token}`, { method: "POST" })).status, 403, "no control header");
    const elsewhere = { ...control, Origin: "http://example.com" };
    assert.equal((await request(`${base}control/pause?token=${token}`, { method: "POST", headers: elsewhere })).status, 403,
                 "another site's page");
    assert.equal((await request(`${base}ws?token=${token}`, { headers: { ...upgrade, Origin: "http://example.com" } })).status,
                 403, "the feed from another site's page");
    assert.equal((await request(`${base}control/pause?token=${token}`)).status, 405, "a control is a POST");
    assert.equal(JSON.parse((await request(`${base}state?token=${token}`)).body).paused, false, "nothing paused it");

    // The stop with the token: the safe stop, exit 130.
    const stop = await request(`${base}control/stop?token=${token}`, { method: "POST", headers: control });
    assert.equal(stop.status, 200, stop.body);
    const exit = await run.exited;
    assert.equal(exit.code, 130, exit.stderr);
    assert.match(exit.stderr.trim().split("\n").pop(), /^rhecs: stopped from the live view after \d+ frames; devices stopped safely$/);
  } finally {
    run.child.kill("SIGKILL");
  }
});

test("a bad --view address is refused before the run, naming what is valid", async () => {
  for (const bad of ["nowhere:80", "127.0.0.1:70000", "1.2.3:80"]) {
    const run = runRhecs(["run", "pipelines/signal_filter.yaml", "--view", bad]);
    const exit = await run.exited;
    assert.equal(exit.code, 2, exit.stderr);
    assert.match(exit.stderr, new RegExp(`--view '${bad.replace(/\./g, "\\.")}': give ADDR:PORT, :PORT or PORT`));
  }
  // A port in use: the server's own reason.
  const first = runRhecs(["run", "pipelines/signal_filter.yaml", "--view", "--set", "run.frames=0", "--set", "run.clock=realtime"]);
  try {
    const port = /:(\d+)\/$/.exec(await first.urlSeen)[1];
    const second = runRhecs(["run", "pipelines/signal_filter.yaml", "--view", `127.0.0.1:${port}`]);
    const exit = await second.exited;
    assert.equal(exit.code, 2, exit.stderr);
    assert.match(exit.stderr, new RegExp(`cannot serve the live view on 127\\.0\\.0\\.1:${port}: `));
  } finally {
    first.child.kill("SIGKILL");
  }
});

test("on the loopback address the view answers only to this machine's names (no DNS rebinding)", async () => {
  const run = runRhecs(["run", "pipelines/signal_filter.yaml", "--view", "--set", "run.frames=0", "--set", "run.clock=realtime"]);
  try {
    const url = await run.urlSeen;
    const port = /:(\d+)\/$/.exec(url)[1];
    assert.equal((await request(url)).status, 200);
    assert.equal((await request(url, { headers: { Host: `localhost:${port}` } })).status, 200);
    // A page at a name of its own that resolves to 127.0.0.1 sends that name: refused, and so
    // are its controls, even with their header and its own origin.
    const evil = { Host: `rebound.example:${port}`, Origin: `http://rebound.example:${port}` };
    assert.equal((await request(url, { headers: evil })).status, 403);
    assert.equal((await request(`${url}state`, { headers: evil })).status, 403);
    assert.equal((await request(`${url}control/stop`, { method: "POST", headers: { ...evil, ...control } })).status, 403);
    assert.equal((await request(`${url}ws`, { headers: { ...evil, ...upgrade } })).status, 403);
    assert.equal(JSON.parse((await request(`${url}state`)).body).paused, false);
    // Two stops (a double click, two pages) are one stop, not a second Ctrl-C: the safe stop's line.
    // Both sent at once: the first may end the run before the second is answered (the server is
    // gone then, and the second meets a closed socket), but at least one must be answered.
    const stops = await Promise.allSettled([0, 1].map(() => request(`${url}control/stop`, { method: "POST", headers: control })));
    assert.ok(stops.some((s) => s.status === "fulfilled" && s.value.status === 200), JSON.stringify(stops));
    for (const s of stops) if (s.status === "fulfilled") assert.equal(s.value.status, 200, s.value.body);
    const exit = await run.exited;
    assert.equal(exit.code, 130, exit.stderr);
    assert.doesNotMatch(exit.stderr, /a second signal/);
    assert.match(exit.stderr.trim().split("\n").pop(), /^rhecs: stopped from the live view after \d+ frames; devices stopped safely$/);
  } finally {
    run.child.kill("SIGKILL");
  }
});
