// The web client end to end in headless Chromium (Debian's chromium, driven by playwright-core)
// against a real `gridleap serve` with a store imported here and two procedural sources. What a
// picture should be comes from the server's HTTP render of the same state, asked for by the
// test, or from geometry the test works out itself (slice planes); never from the page alone.
// Screenshots of every state go to build/web-artefacts/.
//
// Tests of the modes of rendering-model §8-§11 (mode, iso, clip, crop, jitter, slices) skip
// themselves, saying so, while the server's own schemas do not list those fields.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawn, execFileSync } from "node:child_process";
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..", "..");
const artefacts = join(root, "build", "web-artefacts");
mkdirSync(artefacts, { recursive: true });

function gridleapBin() {
  if (process.env.GRIDLEAP_BIN) return process.env.GRIDLEAP_BIN;
  for (const sub of ["debug-asan", "release", "dev", "rel"]) {
    const p = join(root, "build", sub, "server", "cli", "gridleap");
    if (existsSync(p)) return p;
  }
  throw new Error("no gridleap binary: build it or set GRIDLEAP_BIN");
}

const env = { ...process.env, ASAN_OPTIONS: process.env.ASAN_OPTIONS || "detect_leaks=0" };
let server, url, browser, dataDir, caps;

async function startServer(listen) {
  server = spawn(gridleapBin(), [
    "serve", "--listen", listen, "--engine", "reference", "--threads", "2", "--pool-mb", "64", "--data", dataDir,
    "--procedural", "procedural:marschner-lobb?size=32", "--procedural", "procedural:mandelbulb?size=48",
  ], { stdio: ["ignore", "pipe", "inherit"], env });
  const proc = server;
  return new Promise((resolve, reject) => {
    let out = "";
    proc.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/listening on (\S+)/);
      if (m) resolve(m[1]);
    });
    proc.on("exit", (code) => reject(new Error(`server exited ${code}: ${out}`)));
  });
}

async function stopServer() {
  if (server && server.exitCode === null) {
    const exited = new Promise((r) => server.on("exit", r));
    server.kill("SIGTERM");
    await exited;
  }
}

before(async () => {
  // A store, so the page has a dataset that is not procedural to open on.
  dataDir = mkdtempSync(join(tmpdir(), "gridleap-web-"));
  execFileSync(gridleapBin(), ["import", "procedural:mandelbulb?size=40", "-o", join(dataDir, "scan.glstore"), "-q"], { env });
  url = await startServer("127.0.0.1:0");
  const props = async (p) => new Set(Object.keys((await (await fetch(`${url}/proto/${p}`)).json()).properties));
  const render = await props("schemas/render-request.schema.json"), stream = await props("schemas/options.schema.json");
  caps = {
    modes: ["mode", "iso", "clip", "crop", "jitter"].every((k) => render.has(k) && stream.has(k)),
    slice: render.has("slice"),
    jitter: render.has("jitter"),
  };
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
  });
});

after(async () => {
  await browser?.close();
  await stopServer();
  rmSync(dataDir, { recursive: true, force: true });
});

const needsModes = (t) => {
  if (caps.modes) return false;
  t.skip("needs the server of rendering-model §8-§10 (its schemas lack mode, iso, clip, crop, jitter)");
  return true;
};

async function openPage(hash = "", { downloads = false } = {}) {
  const context = await browser.newContext({ viewport: { width: 900, height: 480 }, acceptDownloads: downloads });
  const page = await context.newPage();
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(`${url}/${hash}`);
  page.closeAll = () => context.close();
  return page;
}

async function shot(page, name) {
  await page.screenshot({ path: join(artefacts, `${name}.png`) });
}

// Resolves once the page shows the converged still of its newest update (newer than input
// `after`); returns its input.
async function converged(page, after = 0) {
  await page.waitForFunction((a) => {
    const g = window.gridleap;
    return g && g.last && g.last.converged && g.last.input > a && g.last.input >= g.nextId - 1 && g.frames > 0;
  }, after, { timeout: 120000, polling: 50 });
  await page.waitForTimeout(150); // the drawImage of that frame
  return page.evaluate(() => window.gridleap.last.input);
}

// The 3D view's pixels: lit fraction, a hash, and (raw) the RGB bytes.
async function picture(page, raw = false) {
  return page.evaluate((raw) => {
    const c = document.getElementById("view");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let lit = 0, hash = 0;
    const rgb = raw ? new Array((d.length / 4) * 3) : null;
    for (let i = 0, j = 0; i < d.length; i += 4) {
      if (d[i] + d[i + 1] + d[i + 2] > 24) lit++;
      hash = (hash * 31 + d[i] * 3 + d[i + 1] * 5 + d[i + 2] * 7) >>> 0;
      if (raw) { rgb[j++] = d[i]; rgb[j++] = d[i + 1]; rgb[j++] = d[i + 2]; }
    }
    return { lit: lit / (d.length / 4), hash, w: c.width, h: c.height, rgb };
  }, raw);
}

// RGB bytes of an image (base64) as the browser decodes it.
async function decodeInPage(page, b64) {
  return page.evaluate(async (b64) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const bmp = await createImageBitmap(new Blob([bytes], { type: "image/png" }));
    const c = new OffscreenCanvas(bmp.width, bmp.height), g = c.getContext("2d");
    g.drawImage(bmp, 0, 0);
    const d = g.getImageData(0, 0, bmp.width, bmp.height).data, rgb = [];
    for (let i = 0; i < d.length; i += 4) rgb.push(d[i], d[i + 1], d[i + 2]);
    return { w: bmp.width, h: bmp.height, rgb };
  }, b64);
}

function psnr(a, b) {
  assert.equal(a.length, b.length, "images of different sizes");
  let se = 0;
  for (let i = 0; i < a.length; i++) se += (a[i] - b[i]) ** 2;
  const mse = se / a.length;
  return mse === 0 ? Infinity : 10 * Math.log10((255 * 255) / mse);
}

async function httpRender(body) {
  const r = await fetch(`${url}/api/v1/render`, { method: "POST", body: JSON.stringify(body), headers: { "Content-Type": "application/json" } });
  assert.equal(r.status, 200, await r.clone().text());
  return Buffer.from(await r.arrayBuffer());
}

// Every entry of a zip the server wrote (stored entries, read by their central directory).
function readZip(buf) {
  const eocd = buf.lastIndexOf(Buffer.from([0x50, 0x4b, 0x05, 0x06]));
  assert.ok(eocd >= 0, "no end of central directory");
  const n = buf.readUInt16LE(eocd + 10);
  let cd = buf.readUInt32LE(eocd + 16);
  const out = new Map();
  for (let i = 0; i < n; i++) {
    assert.equal(buf.readUInt32LE(cd), 0x02014b50);
    const method = buf.readUInt16LE(cd + 10), size = buf.readUInt32LE(cd + 20);
    const nlen = buf.readUInt16LE(cd + 28), xlen = buf.readUInt16LE(cd + 30), clen = buf.readUInt16LE(cd + 32);
    const local = buf.readUInt32LE(cd + 42), name = buf.toString("utf8", cd + 46, cd + 46 + nlen);
    assert.equal(method, 0, `${name}: not stored`);
    const data = local + 30 + buf.readUInt16LE(local + 26) + buf.readUInt16LE(local + 28);
    out.set(name, buf.subarray(data, data + size));
    cd += 46 + nlen + xlen + clen;
  }
  return out;
}

// Drags from (x0, y0) to (x1, y1) in page coordinates.
async function dragMouse(page, x0, y0, x1, y1) {
  await page.mouse.move(x0, y0);
  await page.mouse.down();
  await page.mouse.move(x1, y1, { steps: 6 });
  await page.mouse.up();
}

// After each step, changed(what) waits for the converged still and asserts it is a picture not
// seen before on this page (screenshot PREFIX-what); settle() only waits.
async function watchPicture(page, prefix) {
  let input = await converged(page);
  const seen = [(await picture(page)).hash];
  return {
    settle: async () => { input = await converged(page, input); },
    changed: async (what) => {
      input = await converged(page, input);
      const p = await picture(page);
      assert.ok(!seen.includes(p.hash), `${what} did not change the picture`);
      seen.push(p.hash);
      await shot(page, `${prefix}-${what.replace(/ /g, "-")}`);
    },
  };
}

// The scene the 3D view shows, as the page holds it.
const sceneOf = (page) => page.evaluate(() => ({
  camera: window.gridleap.camera.toJSON(), tf: window.gridleap.tfEditor.tf(), shading: window.gridleap.shading,
}));

// A page on marschner-lobb with the given inputs filled in; clicks `button` and returns the bytes
// of the download it makes.
async function downloadFromButton(button, inputs) {
  const page = await openPage("#dataset=marschner-lobb", { downloads: true });
  await converged(page);
  for (const [sel, v] of Object.entries(inputs)) await page.fill(sel, v);
  const [dl] = await Promise.all([page.waitForEvent("download", { timeout: 120000 }), page.click(button)]);
  return { page, bytes: readFileSync(await dl.path()) };
}

test("page loads and streams a picture that is not blank", async () => {
  const page = await openPage("#dataset=marschner-lobb");
  assert.equal(await page.title(), "gridleap");
  await converged(page);
  const p = await picture(page);
  assert.ok(p.w > 0 && p.h > 0);
  assert.ok(p.lit > 0.03, `only ${(100 * p.lit).toFixed(1)}% of the canvas lit`);
  const options = await page.$$eval("#dataset option", (os) => os.map((o) => o.value));
  assert.ok(options.includes("mandelbulb") && options.includes("marschner-lobb") && options.includes("scan"));
  await page.waitForFunction(() => /fps/.test(document.getElementById("overlay").textContent) &&
    /converged/.test(document.getElementById("overlay").textContent), null, { timeout: 60000 });
  await shot(page, "loaded");
  await page.closeAll();
});

test("opens on the store, with a TF from its histogram that leaves the background out", async () => {
  const page = await openPage();
  await converged(page);
  const g = await page.evaluate(() => ({ dataset: window.gridleap.dataset, tf: window.gridleap.tfEditor.tf() }));
  assert.equal(g.dataset, "scan", "the page did not open on the imported store");
  // The histogram as the server counts it; the TF must be transparent up to the median of the
  // voxels that are not background (the most populous bin and the ones below it).
  const h = await (await fetch(`${url}/api/v1/datasets/scan/histogram`)).json();
  let peak = 0;
  h.counts.forEach((c, i) => { if (c > h.counts[peak]) peak = i; });
  const first = peak < h.bins / 10 ? peak + 1 : 0;
  const rest = h.counts.slice(first), total = rest.reduce((a, b) => a + b, 0);
  let acc = 0, median = 1;
  for (let i = 0; i < rest.length; i++) { acc += rest[i]; if (acc >= total / 2) { median = (first + i) / h.bins; break; } }
  const opacityAt = (s) => {
    const o = g.tf.opacity;
    for (let i = 1; i < o.length; i++) if (s <= o[i][0]) return o[i - 1][1] + (o[i][1] - o[i - 1][1]) * (s - o[i - 1][0]) / Math.max(1e-12, o[i][0] - o[i - 1][0]);
    return o[o.length - 1][1];
  };
  assert.equal(opacityAt(median), 0, `opacity ${opacityAt(median)} at the median ${median}`);
  assert.ok(opacityAt(0.999) > 0.2, "the top values are not opaque");
  const p = await picture(page);
  assert.ok(p.lit > 0.02 && p.lit < 0.9, `${(100 * p.lit).toFixed(1)}% lit: blank or fog`);
  await shot(page, "default-tf");
  await page.closeAll();
});

test("a drag, a colour map, an opacity point, a colour point and shading each change the picture", async () => {
  const page = await openPage("#dataset=marschner-lobb");
  const { changed } = await watchPicture(page, "control");
  const triad = () => page.locator("#triad").evaluate((c) => {
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let h = 0, lit = 0;
    for (let i = 0; i < d.length; i += 4) { h = (h * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) >>> 0; if (d[i + 3]) lit++; }
    return { h, lit };
  });
  const triad0 = await triad();
  assert.ok(triad0.lit > 20, "no orientation triad");
  const box = await page.locator("#view").boundingBox();
  await dragMouse(page, box.x + box.width / 2, box.y + box.height / 2, box.x + box.width / 2 + 80, box.y + box.height / 2 + 20);
  await changed("drag");
  assert.notEqual((await triad()).h, triad0.h, "the triad did not turn with the camera");
  await page.selectOption("#preset", "hot");
  await changed("colour map");
  // A new opacity point high above the middle of the histogram.
  const tf = await page.locator("#tf").boundingBox();
  await page.mouse.click(tf.x + tf.width * 0.5, tf.y + 6);
  await changed("opacity point");
  // A new colour point on the strip, then a colour for it from the picker.
  const before = (await page.evaluate(() => window.gridleap.tfEditor.tf().colors)).length;
  await page.mouse.click(tf.x + tf.width * 0.55, tf.y + tf.height - 6);
  const colors = await page.evaluate(() => window.gridleap.tfEditor.tf().colors);
  assert.equal(colors.length, before + 1, "the click on the strip added no colour point");
  await page.locator("#tf-color").evaluate((el) => { el.value = "#00ff40"; el.dispatchEvent(new Event("input")); });
  const picked = await page.evaluate(() => window.gridleap.tfEditor.tf().colors.find((c) => Math.abs(c[0] - 0.55) < 0.02));
  assert.deepEqual(picked.slice(1).map((v) => Math.round(v * 255)), [0, 255, 64]);
  await changed("colour point");
  // Moving that colour point, then removing it.
  await dragMouse(page, tf.x + tf.width * 0.55, tf.y + tf.height - 6, tf.x + tf.width * 0.45, tf.y + tf.height - 6);
  assert.ok(await page.evaluate(() => window.gridleap.tfEditor.tf().colors.some((c) => Math.abs(c[0] - 0.45) < 0.02)));
  await changed("colour point moved");
  await page.mouse.dblclick(tf.x + tf.width * 0.45, tf.y + tf.height - 6);
  assert.equal((await page.evaluate(() => window.gridleap.tfEditor.tf().colors)).length, before);
  await page.check("#shading");
  await changed("shading");
  assert.equal((await page.evaluate(() => window.gridleap.errors)).length, 0);
  await page.closeAll();
});

test("mode, iso value, crop, clip plane and jitter each change the picture", async (t) => {
  if (needsModes(t)) return;
  const page = await openPage("#dataset=marschner-lobb");
  const { changed, settle } = await watchPicture(page, "mode");
  await page.uncheck("#jitter");
  await changed("jitter off");
  await page.check("#jitter");
  await settle();
  for (const m of ["mip", "minip", "iso"]) {
    await page.selectOption("#mode", m);
    await changed(m);
  }
  await page.locator("#iso").evaluate((el) => { el.value = String(Number(el.min) + 0.3 * (el.max - el.min)); el.dispatchEvent(new Event("input")); });
  await changed("iso value");
  await page.selectOption("#mode", "dvr");
  await settle();
  await page.locator(".crop[data-axis='0'] input >> nth=0").evaluate((el) => { el.value = "0.5"; el.dispatchEvent(new Event("input")); });
  await changed("crop");
  await page.check("#clip-on");
  await page.selectOption("#clip-axis", "y");
  await changed("clip plane");
  await page.locator("#clip-offset").evaluate((el) => { el.value = "-0.1"; el.dispatchEvent(new Event("input")); });
  await changed("clip offset");
  assert.equal((await page.evaluate(() => window.gridleap.errors)).length, 0,
    JSON.stringify(await page.evaluate(() => window.gridleap.errors)));
  await page.closeAll();
});

test("a MIP canvas matches the HTTP render of the same state to 40 dB", async (t) => {
  if (needsModes(t)) return;
  const page = await openPage("#dataset=marschner-lobb&mode=mip");
  await converged(page);
  const p = await picture(page, true);
  const s = await sceneOf(page);
  const png = await httpRender({ dataset: "marschner-lobb", camera: s.camera, tf: s.tf, width: p.w, height: p.h, format: "png", mode: "mip", jitter: true });
  const ref = await decodeInPage(page, png.toString("base64"));
  const db = psnr(p.rgb, ref.rgb);
  assert.ok(db >= 40, `MIP canvas vs HTTP render: ${db.toFixed(1)} dB`);
  await shot(page, "mip");
  await page.closeAll();
});

test("a link copied from one tab restores the same view and image in another", async () => {
  const a = await openPage();
  let input = await converged(a);
  const box = await a.locator("#view").boundingBox();
  await dragMouse(a, box.x + 60, box.y + 60, box.x + 140, box.y + 90);
  input = await converged(a, input);
  await a.selectOption("#preset", "viridis");
  input = await converged(a, input);
  const tf = await a.locator("#tf").boundingBox();
  await a.mouse.click(tf.x + tf.width * 0.7, tf.y + 20);
  await converged(a, input);
  await a.waitForTimeout(200); // the hash follows within 50 ms
  const link = a.url();
  const pa = await picture(a);
  const sa = await a.evaluate(() => window.gridleap.viewState());
  const b = await openPage(link.slice(link.indexOf("#")));
  await converged(b);
  const pb = await picture(b);
  const sb = await b.evaluate(() => window.gridleap.viewState());
  assert.deepEqual(sb, sa, "the state restored from the link differs");
  assert.equal(pb.hash, pa.hash, "the restored tab shows another picture");
  await shot(a, "link-source");
  await shot(b, "link-restored");
  await Promise.all([a.closeAll(), b.closeAll()]);
});

test("each slice view is the slice render of its plane; the wheel and a click move the planes", async (t) => {
  if (!caps.slice) {
    t.skip("needs the server of rendering-model §11 (render-request.schema.json lacks slice)");
    return;
  }
  const page = await openPage("#dataset=scan");
  await converged(page);
  const info = await (await fetch(`${url}/api/v1/datasets/scan`)).json();
  // The world box of model §1, and each view's plane through the centre, worked out here.
  const P = info.dims.map((n, i) => n * (info.spacing?.[i] ?? 1)), m = Math.max(...P), half = P.map((v) => v / (2 * m));
  const axes = { 2: [0, 1], 1: [0, 2], 0: [1, 2] };
  const unit = (a) => [0, 1, 2].map((i) => (i === a ? 1 : 0));
  const check = async (label) => {
    await page.waitForFunction(() => window.gridleap.slices.views.every((v) => v.drawn && JSON.stringify(v.drawn) === v.request),
      null, { timeout: 60000, polling: 50 });
    const st = await page.evaluate(() => ({ centre: window.gridleap.slices.centre, window: window.gridleap.slices.window, level: window.gridleap.slices.level }));
    for (const axis of [0, 1, 2]) {
      const sel = `#slice-${"xyz"[axis]}`;
      const { w, h, rgb } = await page.locator(sel).evaluate((c) => {
        const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data, out = [];
        for (let i = 0; i < d.length; i += 4) out.push(d[i], d[i + 1], d[i + 2]);
        return { w: c.width, h: c.height, rgb: out };
      });
      const [r, u] = axes[axis];
      const origin = [0, 0, 0];
      origin[axis] = st.centre[axis];
      const slice = { origin, right: unit(r), up: unit(u), width: Math.max(2 * half[r], (2 * half[u] * w) / h) };
      const tf = { range: [st.level - st.window / 2, st.level + st.window / 2], colors: [[0, 0, 0, 0], [1, 1, 1, 1]], opacity: [[0, 1], [1, 1]] };
      const png = await httpRender({ dataset: "scan", width: w, height: h, format: "png", tf, slice });
      const ref = await decodeInPage(page, png.toString("base64"));
      assert.equal(ref.w, w);
      const db = psnr(rgb, ref.rgb);
      assert.ok(db >= 50, `${label}: slice ${"xyz"[axis]} vs its slice render: ${db.toFixed(1)} dB`);
    }
    await shot(page, `slices-${label}`);
    return st.centre;
  };
  const c0 = await check("centred");
  // The wheel over the axial view moves its plane by one voxel along z.
  const z = await page.locator("#slice-z").boundingBox();
  await page.mouse.move(z.x + z.width / 2, z.y + z.height / 2);
  await page.mouse.wheel(0, 100);
  const c1 = await check("wheel");
  assert.ok(Math.abs(c1[2] - c0[2] - (2 * half[2]) / info.dims[2]) < 1e-9, `z moved from ${c0[2]} to ${c1[2]}`);
  // A click in the axial view centres the others on that point (x and y), z stays.
  await page.mouse.click(z.x + z.width * 0.5 + 10, z.y + z.height * 0.5 - 8);
  const c2 = await check("click");
  assert.ok(c2[0] > c1[0] && c2[1] > c1[1] && c2[2] === c1[2], `centre ${c1} -> ${c2}`);
  // Window and level change the slices.
  await page.locator("#window").evaluate((el) => { el.value = String(el.max / 8); el.dispatchEvent(new Event("input")); });
  await check("window");
  await page.closeAll();
});

test("Save image downloads the converged frame at the chosen size", async () => {
  const { page, bytes: got } = await downloadFromButton("#save-image", { "#out-w": "96", "#out-h": "64" });
  const s = await sceneOf(page);
  const body = { dataset: "marschner-lobb", camera: s.camera, tf: s.tf, shading: s.shading, width: 96, height: 64, format: "png" };
  if (caps.jitter) body.jitter = true; // the 3D view's default
  const want = await httpRender(body);
  const [a, b] = [await decodeInPage(page, got.toString("base64")), await decodeInPage(page, want.toString("base64"))];
  assert.equal(a.w, 96);
  assert.equal(a.h, 64);
  assert.deepEqual(a.rgb, b.rgb, "the saved image is not the converged frame of the view");
  await shot(page, "save-image");
  await page.closeAll();
});

test("Make movie renders an orbit from the view, and recorded keyframes, as server jobs and downloads the frames", async () => {
  const { page, bytes } = await downloadFromButton("#make-movie", { "#out-w": "40", "#out-h": "32", "#movie-frames": "4" });
  const zip = readZip(bytes);
  assert.deepEqual([...zip.keys()].sort(), ["frame_00000.png", "frame_00001.png", "frame_00002.png", "frame_00003.png"]);
  const st = await page.evaluate(() => window.gridleap.movie.status);
  assert.equal(st.state, "done");
  assert.equal(st.frames_done, 4);
  // Frame 0 is the view itself; frame 2 is half way round.
  const s = await sceneOf(page);
  const body = { dataset: "marschner-lobb", camera: s.camera, tf: s.tf, width: 40, height: 32, format: "png" };
  if (JSON.stringify(await page.evaluate(() => window.gridleap.movieJob())).includes('"jitter":true')) body.jitter = true;
  const view0 = await decodeInPage(page, (await httpRender(body)).toString("base64"));
  const f0 = await decodeInPage(page, zip.get("frame_00000.png").toString("base64"));
  const f2 = await decodeInPage(page, zip.get("frame_00002.png").toString("base64"));
  assert.equal(f0.w, 40);
  assert.ok(psnr(f0.rgb, view0.rgb) >= 40, `frame 0 vs the view: ${psnr(f0.rgb, view0.rgb).toFixed(1)} dB`);
  assert.ok(psnr(f2.rgb, view0.rgb) < 40, "frame 2 looks like frame 0");
  await shot(page, "make-movie");
  // Recorded keyframes: the first and the last frame are the two recorded views.
  await page.click("#record-key");
  const box = await page.locator("#view").boundingBox();
  await dragMouse(page, box.x + 40, box.y + 60, box.x + 160, box.y + 100);
  await converged(page, await page.evaluate(() => window.gridleap.last.input));
  await page.click("#record-key");
  const keys = await page.evaluate(() => window.gridleap.keys);
  await page.selectOption("#movie-path", "keyframes");
  await page.fill("#movie-frames", "3");
  const [dl] = await Promise.all([page.waitForEvent("download", { timeout: 120000 }), page.click("#make-movie")]);
  const kz = readZip(readFileSync(await dl.path()));
  assert.equal(kz.size, 3);
  for (const [name, cam] of [["frame_00000.png", keys[0]], ["frame_00002.png", keys[1]]]) {
    const want = await decodeInPage(page, (await httpRender({ ...body, camera: cam })).toString("base64"));
    const got = await decodeInPage(page, kz.get(name).toString("base64"));
    assert.ok(psnr(got.rgb, want.rgb) >= 40, `${name} vs its keyframe: ${psnr(got.rgb, want.rgb).toFixed(1)} dB`);
  }
  await page.closeAll();
});

test("two tabs stream at once", async () => {
  const [a, b] = await Promise.all([openPage("#dataset=marschner-lobb"), openPage("#dataset=mandelbulb")]);
  const [ia, ib] = await Promise.all([converged(a), converged(b)]);
  for (const page of [a, b]) {
    const box = await page.locator("#view").boundingBox();
    await dragMouse(page, box.x + 20, box.y + 20, box.x + 60, box.y + 40);
  }
  await Promise.all([converged(a, ia), converged(b, ib)]);
  const [pa, pb] = await Promise.all([picture(a), picture(b)]);
  assert.ok(pa.lit > 0.01 && pb.lit > 0.01);
  assert.notEqual(pa.hash, pb.hash);
  await Promise.all([a.closeAll(), b.closeAll()]);
});

test("the page reconnects after the server restarts", async () => {
  const page = await openPage("#dataset=marschner-lobb");
  await converged(page);
  const framesBefore = await page.evaluate(() => window.gridleap.frames);
  await stopServer();
  await page.waitForFunction(() => !window.gridleap.connected, null, { timeout: 20000 });
  url = await startServer(url.replace("http://", ""));
  await page.waitForFunction((n) => window.gridleap.connected && window.gridleap.frames > n && window.gridleap.last.converged,
    framesBefore, { timeout: 120000, polling: 100 });
  assert.ok((await picture(page)).lit > 0.03);
  await page.closeAll();
});
