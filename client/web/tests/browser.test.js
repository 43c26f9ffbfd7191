// The web client end to end in headless Chromium (Debian's chromium, driven by playwright-core)
// against a real `gridleap serve`: the page loads, the first frame is not blank, a drag changes
// the picture, a TF edit changes it, two tabs stream at once; and on the default engine (Vulkan,
// a cold session's preview first) the page shows the picture the reference engine renders.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { existsSync } from "node:fs";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..", "..");

function gridleapBin() {
  if (process.env.GRIDLEAP_BIN) return process.env.GRIDLEAP_BIN;
  for (const sub of ["debug-asan", "release", "dev", "rel"]) {
    const p = join(root, "build", sub, "server", "cli", "gridleap");
    if (existsSync(p)) return p;
  }
  throw new Error("no gridleap binary: build it or set GRIDLEAP_BIN");
}

let server, url, browser;

// A `gridleap serve` process on `engine`; resolves to { proc, url } once it listens.
function spawnServer(listen, engine) {
  const proc = spawn(gridleapBin(), [
    "serve", "--listen", listen, "--engine", engine, "--threads", "2", "--pool-mb", "64",
    "--procedural", "procedural:marschner-lobb?size=32", "--procedural", "procedural:mandelbulb?size=48",
  ], { stdio: ["ignore", "pipe", "pipe"], env: { ...process.env, ASAN_OPTIONS: process.env.ASAN_OPTIONS || "detect_leaks=0" } });
  return new Promise((resolve, reject) => {
    let out = "", err = "";
    proc.stderr.on("data", (d) => { err += d; process.stderr.write(d); });
    proc.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/listening on (\S+)/);
      if (m) resolve({ proc, url: m[1] });
    });
    proc.on("exit", (code) => reject(new Error(`server exited ${code}: ${out}${err}`)));
  });
}

async function startServer(listen) {
  const s = await spawnServer(listen, "reference");
  server = s.proc;
  return s.url;
}

async function stopProc(proc) {
  if (proc && proc.exitCode === null) {
    const exited = new Promise((r) => proc.on("exit", r));
    proc.kill("SIGTERM");
    await exited;
  }
}

async function stopServer() {
  await stopProc(server);
}

before(async () => {
  url = await startServer("127.0.0.1:0");
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
  });
});

after(async () => {
  await browser?.close();
  await stopServer();
});

async function openPage(dataset) {
  const page = await browser.newPage({ viewport: { width: 560, height: 260 } });
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(`${url}/#dataset=${dataset}`);
  return page;
}

// Resolves once the page shows a converged still newer than input `after`; returns its input.
async function converged(page, after = 0) {
  await page.waitForFunction((a) => {
    const g = window.gridleap;
    return g && g.last && g.last.converged && g.last.input > a && g.frames > 0;
  }, after, { timeout: 120000, polling: 50 });
  await page.waitForTimeout(100); // the drawImage of that frame
  return page.evaluate(() => window.gridleap.last.input);
}

async function picture(page) {
  return page.evaluate(() => {
    const c = document.getElementById("view");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let lit = 0, hash = 0;
    for (let i = 0; i < d.length; i += 4) {
      if (d[i] + d[i + 1] + d[i + 2] > 24) lit++;
      hash = (hash * 31 + d[i] * 3 + d[i + 1] * 5 + d[i + 2] * 7) >>> 0;
    }
    return { lit: lit / (d.length / 4), hash, w: c.width, h: c.height };
  });
}

test("page loads and streams a picture that is not blank", async () => {
  const page = await openPage("marschner-lobb");
  assert.equal(await page.title(), "gridleap");
  await converged(page);
  const p = await picture(page);
  assert.ok(p.w > 0 && p.h > 0);
  assert.ok(p.lit > 0.03, `only ${(100 * p.lit).toFixed(1)}% of the canvas lit`);
  const options = await page.$$eval("#dataset option", (os) => os.map((o) => o.value));
  assert.ok(options.includes("mandelbulb") && options.includes("marschner-lobb"));
  // The overlay shows the figures of the newest still.
  await page.waitForFunction(() => /fps/.test(document.getElementById("overlay").textContent) &&
    /converged/.test(document.getElementById("overlay").textContent), null, { timeout: 60000 });
  await page.close();
});

test("a drag changes the picture, and so does a TF edit", async () => {
  const page = await openPage("marschner-lobb");
  let input = await converged(page);
  const before = await picture(page);
  const box = await page.locator("#view").boundingBox();
  const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) await page.mouse.move(cx + i * 10, cy + i * 3);
  await page.mouse.up();
  input = await converged(page, input);
  const dragged = await picture(page);
  assert.notEqual(dragged.hash, before.hash, "the drag did not change the picture");
  await page.selectOption("#preset", "hot");
  input = await converged(page, input);
  const recoloured = await picture(page);
  assert.notEqual(recoloured.hash, dragged.hash, "the colour map did not change the picture");
  // An opacity point dragged in the TF editor.
  const tf = await page.locator("#tf").boundingBox();
  await page.mouse.move(tf.x + tf.width - 2, tf.y + 4);
  await page.mouse.down();
  await page.mouse.move(tf.x + tf.width - 2, tf.y + tf.height * 0.8, { steps: 4 });
  await page.mouse.up();
  input = await converged(page, input);
  const edited = await picture(page);
  assert.notEqual(edited.hash, recoloured.hash, "the opacity edit did not change the picture");
  assert.equal((await page.evaluate(() => window.gridleap.errors)).length, 0);
  await page.close();
});

test("two tabs stream at once", async () => {
  const [a, b] = await Promise.all([openPage("marschner-lobb"), openPage("mandelbulb")]);
  const [ia, ib] = await Promise.all([converged(a), converged(b)]);
  // Interact in both at the same time; both keep streaming.
  for (const page of [a, b]) {
    const box = await page.locator("#view").boundingBox();
    await page.mouse.move(box.x + 20, box.y + 20);
    await page.mouse.down();
    await page.mouse.move(box.x + 60, box.y + 40, { steps: 5 });
    await page.mouse.up();
  }
  await Promise.all([converged(a, ia), converged(b, ib)]);
  const [pa, pb] = await Promise.all([picture(a), picture(b)]);
  assert.ok(pa.lit > 0.01 && pb.lit > 0.01);
  assert.notEqual(pa.hash, pb.hash);
  await Promise.all([a.close(), b.close()]);
});

test("the page reconnects after the server restarts", async () => {
  const page = await openPage("marschner-lobb");
  await converged(page);
  const framesBefore = await page.evaluate(() => window.gridleap.frames);
  await stopServer();
  await page.waitForFunction(() => !window.gridleap.connected, null, { timeout: 20000 });
  url = await startServer(url.replace("http://", ""));
  await page.waitForFunction((n) => window.gridleap.connected && window.gridleap.frames > n && window.gridleap.last.converged,
    framesBefore, { timeout: 120000, polling: 100 });
  assert.ok((await picture(page)).lit > 0.03);
  await page.close();
});

// The canvas of a page streaming from a Vulkan server against POST /api/v1/render of the
// reference server for the scene the page sent (camera, TF, shading, size), compared over the
// pixels the volume covers (about 65 dB on lavapipe). The reference PNG is decoded by the page
// itself (an <img>).
test("on the default engine the page shows the reference engine's picture", async (t) => {
  let vk;
  try {
    vk = await spawnServer("127.0.0.1:0", "vulkan");
  } catch (e) {
    if (/vulkan: no /.test(e.message)) return t.skip(`the Vulkan engine cannot run here: ${e.message}`);
    throw e;
  }
  try {
    const page = await browser.newPage({ viewport: { width: 600, height: 200 } });
    const sent = [];
    page.on("websocket", (ws) => ws.on("framesent", (f) => {
      if (typeof f.payload === "string") sent.push(JSON.parse(f.payload));
    }));
    await page.goto(`${vk.url}/#dataset=mandelbulb`);
    await converged(page);
    const state = await page.evaluate(() => {
      const c = document.getElementById("view");
      return { camera: window.gridleap.camera.toJSON(), w: c.width, h: c.height, pass: window.gridleap.last.pass };
    });
    const last = (type) => sent.filter((m) => m.type === type).pop();
    const req = { dataset: "mandelbulb", camera: state.camera, width: state.w, height: state.h, format: "png",
      shading: !!last("options")?.shading };
    if (last("tf")) req.tf = last("tf").tf;
    const res = await fetch(`${url}/api/v1/render`, { method: "POST", body: JSON.stringify(req) });
    assert.equal(res.status, 200, await res.clone().text());
    const png = Buffer.from(await res.arrayBuffer()).toString("base64");
    const db = await page.evaluate(async (png) => {
      const img = new Image();
      img.src = `data:image/png;base64,${png}`;
      await img.decode();
      const c = document.getElementById("view");
      const o = new OffscreenCanvas(c.width, c.height).getContext("2d");
      o.drawImage(img, 0, 0);
      const a = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      const b = o.getImageData(0, 0, c.width, c.height).data;
      let se = 0, n = 0;
      for (let i = 0; i < a.length; i += 4) {
        if (!(a[i] | a[i + 1] | a[i + 2] | b[i] | b[i + 1] | b[i + 2])) continue;
        n++;
        for (let k = 0; k < 3; k++) se += (a[i + k] - b[i + k]) ** 2;
      }
      return { psnr: se ? 10 * Math.log10((255 * 255 * 3 * n) / se) : Infinity, covered: n / (a.length / 4) };
    }, png);
    console.log(`vulkan page vs reference render: ${db.psnr.toFixed(1)} dB over ${(100 * db.covered).toFixed(1)}% ` +
      `of ${state.w}x${state.h}, converged after ${state.pass} passes`);
    assert.ok(db.covered > 0.05, "the volume hardly shows");
    assert.ok(db.psnr >= 50, `${db.psnr.toFixed(1)} dB`);
    assert.equal((await page.evaluate(() => window.gridleap.errors)).length, 0);
    await page.close();
  } finally {
    await stopProc(vk.proc);
  }
});
