// The web page in a real browser: Debian's Chromium, headless, driven by
// playwright-core (no browser download), against the built site
// (target/web, `bash crates/app/web/build.sh`) on a local server. Once on
// WebGL2 and once on WebGPU (SwiftShader):
//   - the page loads without console errors and its first frame comes;
//   - the canvas shows the dog (pixels of a screenshot of the canvas) and
//     the Experts plot draws and moves;
//   - holding W for 3 s moves the dog forward; the Sit button makes it sit;
//   - a file that is no model is refused in words, the dog's glTF is taken;
//   - first, a model that does not download (404) or does not parse: the
//     page says which and why, and nothing panics;
//   - the page's frame rate, real-time factor and network time are printed
//     as one JSON line per backend (docs/web.md), never asserted: they are
//     measurements, and a loaded machine would fail them.
// Exits non-zero on the first failure, saying what failed.
//
//   node tests/web/browser.mjs [webgl|webgpu ...]   (default: both; `none`: the bad-input checks only)
//   MANN_WEB_SITE=dir  MANN_WEB_SCREENSHOTS=dir  CHROMIUM=/usr/bin/chromium

import { createServer } from "node:http";
import { readFile, mkdir, writeFile } from "node:fs/promises";
import { extname, join, resolve, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { execFileSync } from "node:child_process";
import { chromium } from "playwright-core";

const here = dirname(fileURLToPath(import.meta.url));
const site = resolve(process.env.MANN_WEB_SITE ?? join(here, "../../target/web"));
const shots = process.env.MANN_WEB_SCREENSHOTS;
const executablePath = process.env.CHROMIUM ?? "/usr/bin/chromium";
const backends = process.argv.slice(2).length ? process.argv.slice(2).filter((b) => b !== "none") : ["webgl", "webgpu"];

const TYPES = {
  ".html": "text/html", ".js": "text/javascript", ".wasm": "application/wasm",
  ".glb": "model/gltf-binary", ".safetensors": "application/octet-stream",
};

// How the server spoils the model for the bad-input run: null (serves it),
// "missing" (404) or "corrupt" (its first kilobyte only).
let spoilModel = null;

function serve() {
  const server = createServer(async (req, res) => {
    const path = join(site, decodeURIComponent(new URL(req.url, "http://x").pathname).replace(/\/$/, "/index.html"));
    if (!path.startsWith(site)) { res.writeHead(403).end(); return; }
    const isModel = path.endsWith("dog.safetensors");
    if (isModel && spoilModel === "missing") { res.writeHead(404).end("not found"); return; }
    try {
      let body = await readFile(path);
      if (isModel && spoilModel === "corrupt") body = body.subarray(0, 1024);
      res.writeHead(200, { "content-type": TYPES[extname(path)] ?? "application/octet-stream", "content-length": body.length });
      res.end(body);
    } catch {
      res.writeHead(404).end("not found");
    }
  });
  return new Promise((ok) => server.listen(0, "127.0.0.1", () => ok(server)));
}

function fail(backend, what) {
  throw new Error(`[${backend}] ${what}`);
}

const sleep = (ms) => new Promise((ok) => setTimeout(ok, ms));

async function status(page) {
  return JSON.parse(await page.evaluate(() => (window.mannStatus ? window.mannStatus() : "null")));
}

async function waitFor(page, backend, what, seconds, test) {
  const until = Date.now() + seconds * 1e3;
  let s = null;
  while (Date.now() < until) {
    s = await status(page);
    if (s && test(s)) return s;
    await sleep(100);
  }
  fail(backend, `${what} within ${seconds} s; last status: ${JSON.stringify(s)}`);
}

// RGBA pixels of a PNG screenshot, decoded by the browser (no image
// package) in a blank page of its own: decoding in the app's page would
// stall its main thread, and the dog's clock with it.
async function pixels(decoder, png) {
  return decoder.evaluate(async (b64) => {
    const img = new Image();
    img.src = "data:image/png;base64," + b64;
    await img.decode();
    const c = new OffscreenCanvas(img.width, img.height);
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0);
    return { width: img.width, height: img.height, data: Array.from(g.getImageData(0, 0, img.width, img.height).data) };
  }, png.toString("base64"));
}

// Pixels of `shot` inside rect [x0, y0, x1, y1] (CSS px) whose colour is the dog's coat:
// warm (red above green above blue) and saturated, which neither the grey
// ground nor the blue sky nor the grey panels are.
function coatPixels(shot, [x0, y0, x1, y1]) {
  let n = 0;
  for (let y = Math.max(0, y0 | 0); y < Math.min(shot.height, y1 | 0); y++) {
    for (let x = Math.max(0, x0 | 0); x < Math.min(shot.width, x1 | 0); x++) {
      const i = (y * shot.width + x) * 4;
      const [r, g, b] = [shot.data[i], shot.data[i + 1], shot.data[i + 2]];
      if (r > g + 12 && g > b + 8 && r - b > 40) n++;
    }
  }
  return n;
}

function distinctColours(shot, [x0, y0, x1, y1]) {
  const seen = new Set();
  for (let y = y0 | 0; y < (y1 | 0); y++) {
    for (let x = x0 | 0; x < (x1 | 0); x++) {
      const i = (y * shot.width + x) * 4;
      seen.add((shot.data[i] << 16) | (shot.data[i + 1] << 8) | shot.data[i + 2]);
    }
  }
  return seen.size;
}

function changedPixels(a, b, [x0, y0, x1, y1]) {
  let n = 0;
  for (let y = y0 | 0; y < (y1 | 0); y++) {
    for (let x = x0 | 0; x < (x1 | 0); x++) {
      const i = (y * a.width + x) * 4;
      if (Math.abs(a.data[i] - b.data[i]) + Math.abs(a.data[i + 1] - b.data[i + 1]) + Math.abs(a.data[i + 2] - b.data[i + 2]) > 30) n++;
    }
  }
  return n;
}

async function run(browser, url, backend) {
  const decoder = await browser.newPage();
  const page = await browser.newPage({ viewport: { width: 1280, height: 720 } });
  const errors = [];
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  const opened = Date.now();
  await page.goto(`${url}/?backend=${backend}`);
  const first = await waitFor(page, backend, "the first frame", 30, (s) => s.ready && s.frames >= 1);
  const firstFrameS = (Date.now() - opened) / 1e3;
  const adapter = first.adapter;
  // Let it settle (shaders, the first panels), then look.
  await waitFor(page, backend, "60 frames", 60, (s) => s.frames >= 60);
  const canvas = page.locator("#mann-canvas");
  const grab = async (name) => {
    const png = await canvas.screenshot();
    if (shots) {
      await mkdir(shots, { recursive: true });
      await writeFile(join(shots, `${backend}-${name}.png`), png);
    }
    return pixels(decoder, png);
  };
  const s0 = await status(page);
  const shot = await grab("standing");
  const plot = s0.experts_plot ?? fail(backend, "the page's status names no Experts plot");
  const viewport = s0.viewport ?? fail(backend, "the page's status names no scene viewport");
  const coat = coatPixels(shot, viewport);
  if (coat < 400) fail(backend, `the canvas shows no dog: ${coat} coat-coloured pixels in the scene`);
  const colours = distinctColours(shot, plot);
  if (colours < 8) fail(backend, `the Experts plot is blank: ${colours} colours in it`);

  // Hold W for 3 s: the dog goes forward.
  await page.evaluate(() => document.getElementById("mann-canvas").focus());
  const before = await status(page);
  await page.keyboard.down("KeyW");
  await sleep(3000);
  const during = await status(page);
  await page.keyboard.up("KeyW");
  const moved = Math.hypot(during.root[0] - before.root[0], during.root[2] - before.root[2]);
  if (moved < 1.0) fail(backend, `holding W for 3 s moved the dog ${moved.toFixed(2)} m`);
  if (during.speed_mps < 0.5) fail(backend, `holding W: speed ${during.speed_mps.toFixed(2)} m/s`);
  const moving = await grab("walking");
  const plotMoved = changedPixels(shot, moving, plot);
  if (plotMoved < 50) fail(backend, `the Experts plot did not move in 3 s (${plotMoved} px changed)`);

  // The Sit button (as the page's status places it): the dog sits.
  await waitFor(page, backend, "the dog slowing down", 5, (s) => s.speed_mps < 0.3);
  const [x, y] = (await status(page)).buttons.sit ?? fail(backend, "the page's status names no Sit button");
  await page.mouse.click(x, y);
  const sat = await waitFor(page, backend, "the dog sitting after the Sit button", 5, (s) => s.actions.sit > 0.5);
  await grab("sitting");

  // Files dropped on the page: one that is no model is refused in words and
  // the dog keeps running; the dog's own glTF is taken as the character.
  const drop = (name, url) => page.evaluate(async ({ name, url }) => {
    const dt = new DataTransfer();
    const blob = url ? await (await fetch(url)).blob() : new Blob(["not a model"]);
    dt.items.add(new File([blob], name));
    const canvas = document.getElementById("mann-canvas");
    canvas.dispatchEvent(new DragEvent("drop", { dataTransfer: dt, bubbles: true, cancelable: true }));
  }, { name, url });
  const framesBefore = (await status(page)).frames;
  await drop("notes.txt", null);
  const refused = await waitFor(page, backend, "a word on the dropped notes.txt", 10, (s) => s.files && /notes\.txt/.test(s.files[1]));
  if (refused.files[0]) fail(backend, `notes.txt was taken as a model: ${refused.files[1]}`);
  await waitFor(page, backend, "frames after the refused file", 10, (s) => s.frames > framesBefore + 5);
  await drop("dog.glb", "assets/dog.glb");
  const taken = await waitFor(page, backend, "the dropped dog.glb", 20, (s) => s.files && /dog\.glb/.test(s.files[1]));
  if (!taken.files[0]) fail(backend, `the dropped dog.glb was refused: ${taken.files[1]}`);

  // The recording, downloaded by the browser (a page has no folder to save in).
  // The Files panel is at the bottom of the scrolling left panel: scroll to it first.
  await page.mouse.move(150, 400);
  for (let i = 0; i < 10 && !((await status(page)).buttons.download_bvh?.[1] < 700); i++) {
    await page.mouse.wheel(0, 400);
    await sleep(500);
  }
  const [bx, by] = (await status(page)).buttons.download_bvh ?? fail(backend, "the page's status names no Download BVH button");
  const downloads = [];
  page.on("download", (d) => downloads.push(d));
  await page.mouse.click(bx, by);
  const until = Date.now() + 10e3;
  while (downloads.length < 2 && Date.now() < until) await sleep(100);
  const names = downloads.map((d) => d.suggestedFilename());
  if (!names.some((n) => n.endsWith(".bvh")) || !names.some((n) => n.endsWith(".script.json"))) {
    fail(backend, `Download BVH gave ${JSON.stringify(names)}; status ${JSON.stringify((await status(page)).files)}`);
  }
  const bvh = await readFile(await downloads.find((d) => d.suggestedFilename().endsWith(".bvh")).path(), "utf8");
  if (!bvh.startsWith("HIERARCHY") || !/Frames:\s*[1-9]/.test(bvh)) fail(backend, `the downloaded BVH is not one: ${bvh.slice(0, 80)}`);

  // The page's own figures over the run.
  const summary = JSON.parse(await page.evaluate(() => window.mannSummary()));
  // The network alone, after the figures above (it holds the page's thread).
  const bench = await pairedBench(page);
  await page.close();
  await decoder.close();
  const figures = {
    backend, adapter, first_frame_s: +firstFrameS.toFixed(2), fps: +summary.fps.toFixed(1),
    real_time_factor: +summary.real_time_factor.toFixed(3), dropped_s: summary.dropped_s,
    network_us_per_step: +(summary.network_ms_per_step * 1e3).toFixed(0), kernel: summary.kernel,
    ...bench,
    refused_drop: refused.files[1], downloads: names, walked_m: +moved.toFixed(2), sit_weight: +sat.actions.sit.toFixed(2), coat_px: coat, plot_colours: colours,
    mean_sim_ms: summary.mean_sim_ms, mean_ui_ms: summary.mean_ui_ms, mean_draw_ms: summary.mean_draw_ms,
    mean_present_ms: summary.mean_present_ms, simulated_s: summary.simulated_s, wall_s: summary.wall_s,
  };
  console.log(JSON.stringify(figures));
  if (errors.length) fail(backend, `console errors:\n  ${errors.join("\n  ")}`);
}

// The same network natively, one thread, AVX2 where the CPU has it (if
// `mann` is built): the median step of `steps`.
function nativeBench(steps) {
  const mann = join(here, "../../target/release/mann");
  const model = join(here, "../../assets/models/dog.safetensors");
  try {
    const out = execFileSync(mann, ["bench", model, "--threads", "1", "--steps", String(steps), "--json"], { encoding: "utf8", stdio: ["ignore", "pipe", "ignore"] });
    return JSON.parse(out.trim().split("\n").pop());
  } catch {
    return null;
  }
}

// The page's network step beside the native one, in pairs: a round in the
// page (`mannBench`, median of ten rounds of 50 steps) then a native round
// straight after, seven times. This machine's memory bandwidth, which bounds
// one dog's step, moves with its neighbours' load by ±30 % within a minute;
// each pair sees the same, so the ratio's median is the page's own cost.
async function pairedBench(page) {
  const pairs = [];
  for (let i = 0; i < 7; i++) {
    const pageUs = await page.evaluate(() => window.mannBench(500));
    const native = nativeBench(500);
    pairs.push({ page: pageUs, native: native?.median_us_per_step ?? null, kernel: native?.kernel ?? null });
  }
  const median = (v) => { const s = [...v].sort((a, b) => a - b); return s[s.length >> 1]; };
  const pageUs = median(pairs.map((p) => p.page));
  if (pairs.some((p) => p.native === null)) return { bench_us_per_step: +pageUs.toFixed(0), native_bench_us_per_step: null };
  const ratios = pairs.map((p) => p.page / p.native).sort((a, b) => a - b);
  return {
    bench_us_per_step: +pageUs.toFixed(0),
    native_bench_us_per_step: +median(pairs.map((p) => p.native)).toFixed(0),
    native_kernel: pairs[0].kernel,
    bench_ratio_to_native: +median(ratios).toFixed(2),
    bench_ratio_range: [+ratios[0].toFixed(2), +ratios[ratios.length - 1].toFixed(2)],
  };
}

// A model that does not download, or does not parse: the page says which
// file and why, in words, and nothing panics.
async function badModel(browser, url, how, expected) {
  spoilModel = how;
  const page = await browser.newPage();
  const panics = [];
  page.on("pageerror", (e) => panics.push(String(e)));
  page.on("console", (m) => { if (/panicked/.test(m.text())) panics.push(m.text()); });
  try {
    await page.goto(`${url}/?backend=webgl`);
    const until = Date.now() + 20e3;
    let said = "";
    while (Date.now() < until && !expected.test(said)) {
      await sleep(200);
      said = await page.evaluate(() => document.getElementById("mann-status").textContent);
    }
    if (!expected.test(said)) fail(`model ${how}`, `the page says "${said}", not ${expected}`);
    if (panics.length) fail(`model ${how}`, `a panic: ${panics.join("; ")}`);
    console.log(JSON.stringify({ bad_input: `model ${how}`, page_says: said }));
  } finally {
    spoilModel = null;
    await page.close();
  }
}

const server = await serve();
const url = `http://127.0.0.1:${server.address().port}`;
let failed = false;
{
  const browser = await chromium.launch({ executablePath, headless: true, args: ["--no-sandbox", "--disable-background-networking"] });
  try {
    await badModel(browser, url, "missing", /assets\/dog\.safetensors.*404/);
    await badModel(browser, url, "corrupt", /built-in model/);
  } catch (e) {
    console.error(String(e.message ?? e));
    failed = true;
  } finally {
    await browser.close();
  }
}
for (const backend of backends) {
  const args = [
    "--no-sandbox", "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--disable-quic", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
  ];
  // WebGPU on SwiftShader: without Vulkan for ANGLE and the compositor too,
  // this Chromium loses the device at once ("Device was destroyed") and the
  // canvas stays empty (probed with a page that only clears its canvas).
  if (backend === "webgpu") {
    args.push("--enable-unsafe-webgpu", "--use-webgpu-adapter=swiftshader", "--enable-features=Vulkan", "--use-vulkan=swiftshader");
    args[args.indexOf("--use-angle=swiftshader")] = "--use-angle=vulkan";
  }
  const browser = await chromium.launch({ executablePath, headless: true, args });
  try {
    await run(browser, url, backend);
  } catch (e) {
    console.error(String(e.message ?? e));
    failed = true;
  } finally {
    await browser.close();
  }
}
server.close();
process.exit(failed ? 1 : 0);
