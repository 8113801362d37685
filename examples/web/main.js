// The page's logic: loads the wasm build of Veach (pkg/, made by build.sh), uploads the
// chosen scene, and runs sample passes one after another, drawing the image on the canvas.
//
// With `?test=URL` it renders once without the controls, as the suite's browser test does:
// `?test=/result&method=pt&width=32&height=32&depth=4&spp=64&seed=1` posts
// {adapter, mean, variance, …, errors} as JSON to URL when done; `&scene=URL` renders the
// glTF fetched from there (through the same bytes as a dropped file) instead of the Cornell box.
import init, { Veach } from "./pkg/veach_web.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const errors = [];
let veach = null;
let running = false;
let generation = 0;
// The render loop in progress (a promise), awaited before another starts.
let loop = Promise.resolve();
// Every call on the renderer goes through this queue, one at a time (a save while rendering
// waits for the pass in progress).
let queue = Promise.resolve();
function serial(f) {
  const p = queue.then(f);
  queue = p.catch(() => {});
  return p;
}

function report(e) {
  const msg = e && e.message ? e.message : String(e);
  errors.push(msg);
  $("error").textContent = errors.join("\n");
  console.error(msg);
}
window.addEventListener("error", (e) => report(e.error || e.message));
window.addEventListener("unhandledrejection", (e) => report(e.reason));

async function load(bytes, name) {
  running = false;
  generation++;
  await loop;
  $("status").textContent = `loading ${name}…`;
  veach = await Veach.create(bytes);
  $("status").textContent = `${name}: ${veach.triangles()} triangles on ${veach.adapter()}`;
}

function settings() {
  return {
    method: $("method").value,
    width: Math.max(1, $("width").valueAsNumber | 0),
    height: Math.max(1, $("height").valueAsNumber | 0),
    depth: Math.max(1, $("depth").valueAsNumber | 0),
  };
}

const exposure = () => $("exposure").valueAsNumber || 1;

// Draws `o.rgba` (a read of the render of settings `s`).
function draw(s, o) {
  const canvas = $("canvas");
  if (canvas.width !== s.width || canvas.height !== s.height) {
    canvas.width = s.width;
    canvas.height = s.height;
  }
  canvas.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(o.rgba.buffer), s.width, s.height), 0, 0);
}

// Renders passes until stopped, redrawing about four times a second; prints the
// `veach bench`-style line (paths per second of GPU time, and of wall time) as it goes.
function render() {
  running = false;
  const mine = ++generation;
  loop = loop.then(() => renderLoop(mine));
  return loop;
}

async function renderLoop(mine) {
  if (!veach || mine !== generation) return;
  const s = settings();
  await serial(() => veach.start(s.method, s.width, s.height, s.depth, 0));
  $("canvas").width = s.width;
  $("canvas").height = s.height;
  running = true;
  const t0 = performance.now();
  let lastDraw = 0;
  // ?shot=N: stop after N passes and say so in the title (screenshot.mjs waits for it).
  const shot = +(params.get("shot") || 0);
  while (running && mine === generation) {
    const passes = await serial(() => veach.run_pass());
    const now = performance.now();
    const last = shot > 0 && passes >= shot;
    if (last || now - lastDraw > 250) {
      lastDraw = now;
      const o = await serial(() => veach.read(exposure()));
      draw(s, o);
      const wall = (now - t0) / 1000;
      $("status").textContent = `${s.method} ${s.width}×${s.height}, depth ${s.depth}: ${passes} spp, ` +
        `${(o.paths / wall / 1e6).toFixed(3)} M paths/s`;
      $("bench").textContent = benchLine(s, o, passes, wall);
    }
    if (last) {
      running = false;
      document.title = "done";
    }
  }
}

function benchLine(s, o, passes, wall) {
  return `bench: method ${s.method}  ${s.width}x${s.height}  depth ${s.depth}  passes ${passes}  ` +
    `M paths/s ${(o.paths / o.render_s / 1e6).toFixed(4)}  (wall ${(o.paths / wall / 1e6).toFixed(4)})  ` +
    `M rays/s ${((o.extension_rays + o.shadow_rays) / o.render_s / 1e6).toFixed(4)}  adapter ${veach.adapter()}`;
}

function download(bytes, name, type) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([bytes], { type }));
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

async function files(list) {
  const f = list[0];
  if (!f) return;
  await load(new Uint8Array(await f.arrayBuffer()), f.name);
  await render();
}

async function interactive() {
  for (const k of ["method", "width", "height", "depth"]) {
    if (params.has(k)) $(k).value = params.get(k);
  }
  $("render").onclick = () => render().catch(report);
  $("stop").onclick = () => { running = false; };
  $("cornell").onclick = () => load(new Uint8Array(), "Cornell box").then(render).catch(report);
  $("file").onchange = (e) => files(e.target.files).catch(report);
  const drop = $("drop");
  drop.ondragover = (e) => { e.preventDefault(); drop.classList.add("over"); };
  drop.ondragleave = () => drop.classList.remove("over");
  drop.ondrop = (e) => { e.preventDefault(); drop.classList.remove("over"); files(e.dataTransfer.files).catch(report); };
  $("png").onclick = async () => veach &&
    download(await serial(() => veach.png(exposure())), "veach.png", "image/png");
  $("exr").onclick = async () => veach && download(await serial(() => veach.exr()), "veach.exr", "image/x-exr");
  await load(new Uint8Array(), "Cornell box");
  await render();
}

// One render of the settings in the URL, posted back as JSON (the suite's browser test).
async function test(url) {
  const out = { errors };
  try {
    const s = {
      method: params.get("method") || "pt",
      width: +(params.get("width") || 32),
      height: +(params.get("height") || 32),
      depth: +(params.get("depth") || 4),
    };
    const spp = +(params.get("spp") || 16);
    $("width").value = s.width;
    $("height").value = s.height;
    const scene = params.get("scene");
    let bytes = new Uint8Array();
    if (scene) {
      const res = await fetch(scene);
      if (!res.ok) throw new Error(`${scene}: HTTP ${res.status}`);
      bytes = new Uint8Array(await res.arrayBuffer());
    }
    await load(bytes, scene || "Cornell box");
    out.adapter = veach.adapter();
    veach.start(s.method, s.width, s.height, s.depth, +(params.get("seed") || 0));
    const t0 = performance.now();
    let passes = 0;
    while (passes < spp) passes = await veach.run_pass();
    const wall = (performance.now() - t0) / 1000;
    const o = await veach.read(1);
    draw(s, o);
    out.width = o.width;
    out.height = o.height;
    out.spp = o.spp;
    out.paths = o.paths;
    out.render_s = o.render_s;
    out.wall_s = wall;
    out.mean = Array.from(o.mean);
    out.variance = Array.from(o.variance);
    out.bench = benchLine(s, o, passes, wall);
    $("bench").textContent = out.bench;
  } catch (e) {
    report(e);
  }
  out.errors = errors;
  await fetch(url, { method: "POST", body: JSON.stringify(out) });
  document.title = "done";
}

await init();
if (params.has("test")) {
  await test(params.get("test"));
} else {
  await interactive();
}
