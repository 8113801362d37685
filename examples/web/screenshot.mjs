// Takes the README's screenshot of the page: headless Chromium (WebGPU on SwiftShader) opens
// URL, waits until the page's title is "done" (index.html?shot=N: after N passes) and saves a
// PNG of the window. Uses the DevTools protocol over Node's WebSocket:
//   node --experimental-websocket examples/web/screenshot.mjs URL OUT.png
import { spawn } from "node:child_process";
import { writeFileSync, mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";

const [url, out] = process.argv.slice(2);
const port = 9333;
const profile = mkdtempSync(join(tmpdir(), "veach-shot-"));
const chrome = spawn("chromium", [
  "--headless=new", "--enable-unsafe-webgpu", "--no-sandbox", "--disable-gpu-sandbox",
  `--remote-debugging-port=${port}`, `--user-data-dir=${profile}`, "--window-size=820,720",
  "about:blank",
], { stdio: "ignore" });
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
try {
  let page = null;
  for (let i = 0; i < 100 && !page; i++) {
    await sleep(100);
    try {
      const list = await (await fetch(`http://127.0.0.1:${port}/json/list`)).json();
      page = list.find((t) => t.type === "page");
    } catch { /* not listening yet */ }
  }
  if (!page) throw new Error("chromium's DevTools endpoint did not come up");
  const ws = new WebSocket(page.webSocketDebuggerUrl);
  await new Promise((r) => ws.addEventListener("open", r, { once: true }));
  let id = 0;
  const pending = new Map();
  ws.addEventListener("message", (e) => {
    const m = JSON.parse(e.data);
    if (pending.has(m.id)) { pending.get(m.id)(m); pending.delete(m.id); }
  });
  const call = (method, params = {}) => new Promise((r) => {
    pending.set(++id, r);
    ws.send(JSON.stringify({ id, method, params }));
  });
  await call("Page.navigate", { url });
  const start = Date.now();
  for (;;) {
    const r = await call("Runtime.evaluate", { expression: "document.title" });
    if (r.result && r.result.result.value === "done") break;
    if (Date.now() - start > 600000) throw new Error("the page did not finish in 10 minutes");
    await sleep(500);
  }
  const shot = await call("Page.captureScreenshot", { format: "png" });
  writeFileSync(out, Buffer.from(shot.result.data, "base64"));
  console.log(`saved ${out} after ${((Date.now() - start) / 1000).toFixed(1)} s`);
  ws.close();
} finally {
  chrome.kill();
  await sleep(200);
  rmSync(profile, { recursive: true, force: true });
}
