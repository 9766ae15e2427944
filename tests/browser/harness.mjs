// What the browser tests share: the rhecs tool run as a child process, and Debian's chromium
// driven by playwright-core (no browser of its own is downloaded).
import { spawn } from "node:child_process";
import { mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";

export const sourceDir = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
const buildDir = process.env.RHECS_BUILD_DIR || path.join(sourceDir, "build");
export const rhecsBinary = process.env.RHECS_BINARY || path.join(buildDir, "bin/rhecs");
/// Screenshots and other things a person may want to look at after the run.
export const artifactDir = process.env.RHECS_ARTIFACT_DIR || path.join(buildDir, "test-artifacts");

export function tempDir() {
  return mkdtempSync(path.join(tmpdir(), "rhecs-browser-"));
}

/// `rhecs ARGS...`, its stderr collected; `urlSeen` resolves with the live view's address when it
/// prints it, `exited` with { code, signal, stderr }.
export function runRhecs(args, options = {}) {
  const child = spawn(rhecsBinary, args, { cwd: options.cwd || sourceDir, stdio: ["ignore", "pipe", "pipe"] });
  let stderr = "";
  let resolveUrl, rejectUrl;
  const urlSeen = new Promise((resolve, reject) => (resolveUrl = resolve, rejectUrl = reject));
  urlSeen.catch(() => {});  // awaited by the tests that need it; a run that fails early is theirs to report
  child.stdout.on("data", () => {});
  child.stderr.on("data", (chunk) => {
    stderr += chunk;
    const m = /live view at (http:\/\/\S+)/.exec(stderr);
    if (m) resolveUrl(m[1]);
  });
  const exited = new Promise((resolve) => child.on("exit", (code, signal) => {
    rejectUrl(new Error(`rhecs exited (${code ?? signal}) before it served the view:\n${stderr}`));
    resolve({ code, signal, stderr });
  }));
  return { child, urlSeen, exited, stderr: () => stderr };
}

/// Waits for `check()` to return a truthy value (polled), or fails naming `what`.
export async function until(check, what, timeoutMs = 20000) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const value = await check();
    if (value) return value;
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 50));
  }
}

export const chromiumPath = process.env.RHECS_CHROMIUM || "/usr/bin/chromium";
/// As root, without the sandbox; no background connections (a closed network refuses them).
export const chromiumFlags = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                              "--disable-component-update", "--disable-sync"];

/// Debian's chromium, headless, driven by playwright-core.
export async function openBrowser() {
  let playwright;
  try {
    playwright = await import("playwright-core");
  } catch (e) {
    throw new Error(`playwright-core is not installed in tests/browser (bash .ci/deps installs it with npm ci): ${e.message}`);
  }
  return playwright.chromium.launch({ executablePath: chromiumPath, args: chromiumFlags });
}

/// A page whose console messages and errors are all kept in `consoleLines`.
export async function newPage(browser) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  const consoleLines = [];
  page.on("console", (m) => consoleLines.push(`${m.type()}: ${m.text()}`));
  page.on("pageerror", (e) => consoleLines.push(`pageerror: ${e.message}`));
  return { page, consoleLines };
}

/// A CSV file's rows as objects keyed by its header.
export function parseCsv(text) {
  const [head, ...rows] = text.trim().split("\n");
  const names = head.split(",");
  return rows.map((r) => Object.fromEntries(r.split(",").map((v, i) => [names[i], v])));
}
