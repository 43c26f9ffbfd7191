// The gridleap web client: one WebSocket stream shown on the 3D view, three slice views beside
// it, and the panel: dataset, camera reset, shading, jitter, compositing mode and iso value, the
// TF editor (opacity and colour points over the histogram), crop box and clip plane, slice
// window and level, Save image, Make movie. The whole view lives in the URL's hash
// (view-state.js). State for tests is on window.gridleap.
import { decodeFrame, mimeType, msg } from "./protocol.js";
import { OrbitCamera } from "./camera.js";
import { PRESETS, TfEditor, defaultTf } from "./tf-editor.js";
import { parseHash, formatHash } from "./view-state.js";
import { SliceViews } from "./slice-views.js";
import { drawLegend, drawTriad } from "./view-overlays.js";
import { Api, download } from "./api.js";

const $ = (id) => document.getElementById(id);
const view = $("view"), overlay = $("overlay"), statusLine = $("status");
const initial = parseHash(location.hash || location.search.replace(/^\?/, "#"));
const token = initial.token || "";
const api = new Api(token);

const FULL_CROP = [0, 0, 0, 1, 1, 1];
const state = {
  ws: null, connected: false, welcome: null, dataset: initial.dataset || "", info: null, datasets: [],
  camera: new OrbitCamera(), shading: initial.shading ?? false, nextId: 1, sent: new Map(),
  mode: initial.mode || "dvr", iso: initial.iso ?? null, crop: initial.crop || [...FULL_CROP],
  clip: initial.clip || null, jitter: initial.jitter ?? true, keys: [],
  caps: { stream: new Set(), render: new Set(), job: new Set(), jobOptions: new Set() },
  frames: 0, frameTimes: [], last: null, latencyMs: 0, stats: null, errors: [], retry: 0,
  histogram: null, movie: null, saved: null,
};
window.gridleap = state;
if (initial.cam) state.camera.fromParams(initial.cam);

const ctx = view.getContext("2d");
const tfEditor = new TfEditor($("tf"), $("tf-color"), (tf) => {
  $("preset").value = "";
  sendTf(tf);
  viewChanged();
});
const slices = new SliceViews($("slices"), (body, signal) => api.render(body, signal), () => viewChanged());
state.tfEditor = tfEditor;
state.slices = slices;

function send(m) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(m));
}
function nextId() {
  const id = state.nextId++;
  state.sent.set(id, performance.now());
  if (state.sent.size > 256) state.sent.delete(state.sent.keys().next().value);
  return id;
}

// The mode fields (model §8-§10) of the view. all: every field, as the stream needs them to
// reset what an earlier message set; otherwise only those that differ from the defaults.
function modeFields(all) {
  const f = {};
  if (all || state.mode !== "dvr") f.mode = state.mode;
  if (state.mode === "iso" && state.iso !== null) f.iso = state.iso;
  if (all || state.clip) f.clip = state.clip ? [{ normal: [...state.clip.normal], offset: state.clip.offset }] : [];
  if (all || state.crop.some((u, i) => u !== FULL_CROP[i])) f.crop = [...state.crop];
  if (all || state.jitter) f.jitter = state.jitter;
  return f;
}
const pick = (fields, allowed) => Object.fromEntries(Object.entries(fields).filter(([k]) => allowed.has(k)));
// Fields this server would not understand; jitter is left out quietly where it is missing (the
// picture only keeps its wood grain), the others change what the picture means.
const modesUnsupported = (fields, allowed) => Object.keys(fields).filter((k) => k !== "jitter" && !allowed.has(k));

// What POST /api/v1/render needs to make the 3D view's converged frame at width x height.
state.renderBody = (width, height) => ({
  dataset: state.dataset, camera: state.camera.toJSON(), tf: tfEditor.tf(), shading: state.shading,
  width, height, format: "png", ...pick(modeFields(false), state.caps.render),
});

function sendOptions() {
  const o = { shading: state.shading };
  Object.assign(o, pick(modeFields(true), state.caps.stream));
  send(msg.options({ ...o, id: nextId() }));
}
function noteUnsupported() {
  const missing = modesUnsupported(modeFields(false), state.caps.stream);
  statusLine.textContent = missing.length ? `this server does not render ${missing.join(", ")}` : "";
}

// Pointer events can come far faster than frames (and than the server's message rate limit):
// send at most one camera update per animation frame, the newest.
let cameraPending = null;
function sendCamera(moving) {
  const first = cameraPending === null;
  cameraPending = cameraPending === false ? false : moving;
  drawTriad($("triad"), state.camera.frame());
  viewChanged();
  if (!first) return;
  requestAnimationFrame(() => {
    const m = cameraPending;
    cameraPending = null;
    send(msg.camera(state.camera.toJSON(), nextId(), m));
  });
}
function sendTf(tf) { send(msg.tf(tf, nextId())); }
let lastViewport = "";
function sendViewport(force) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(view.clientWidth)), h = Math.max(1, Math.round(view.clientHeight));
  const key = `${w}x${h}@${dpr}`;
  if (key === lastViewport && force !== true) return; // the observer also fires with no change
  lastViewport = key;
  view.width = Math.round(w * dpr);
  view.height = Math.round(h * dpr);
  send(msg.viewport(Math.min(w, 8192), Math.min(h, 8192), dpr, nextId()));
}

// The URL follows the view (replaceState: no history entry per drag).
let hashTimer = 0;
state.viewState = () => ({
  token, dataset: state.dataset, cam: state.camera.toParams(), tf: tfEditor.tf(), shading: state.shading,
  mode: state.mode, iso: state.iso, crop: state.crop, clip: state.clip, jitter: state.jitter,
  slice: [...slices.centre], wl: [slices.window, slices.level],
});
function viewChanged() {
  clearTimeout(hashTimer);
  hashTimer = setTimeout(() => {
    const h = formatHash(state.viewState());
    if (h !== location.hash) history.replaceState(null, "", h);
  }, 50);
  drawLegend($("legend"), tfEditor.tf(), state.info?.value_range);
  slices.update();
}
// A hash typed or pasted into this tab is a new view: start over from it.
window.addEventListener("hashchange", () => location.reload());

async function loadDatasets() {
  const list = (await api.datasets()).filter((d) => !d.error);
  state.datasets = list;
  const sel = $("dataset");
  sel.innerHTML = "";
  for (const d of list) {
    const o = document.createElement("option");
    o.value = d.id;
    o.textContent = `${d.id} (${d.dims.join("×")} ${d.dtype})`;
    sel.appendChild(o);
  }
  // A link's dataset, else the first that is not procedural: what a person imported.
  if (!list.some((d) => d.id === state.dataset))
    state.dataset = (list.find((d) => d.kind !== "procedural") || list[0])?.id || "";
  sel.value = state.dataset;
}

async function loadCapabilities() {
  const [stream, render, job, jobOptions] = await Promise.all([
    api.schemaProperties("schemas/options.schema.json"),
    api.schemaProperties("schemas/render-request.schema.json"),
    api.schemaProperties("batch-job.schema.json"),
    api.schemaProperties("batch-job.schema.json", (s) => s.properties?.options),
  ]);
  state.caps = { stream, render, job, jobOptions };
  slices.enabled = render.has("slice");
}

// A dataset's first view: the TF from its histogram, iso and window/level from its value range
// (a link's own values win).
async function prepareDataset(fromLink) {
  const info = state.datasets.find((d) => d.id === state.dataset);
  state.info = info || null;
  state.histogram = null;
  try { state.histogram = await api.histogram(state.dataset); } catch { /* the editor works without it */ }
  tfEditor.setHistogram(state.histogram);
  const tf = fromLink && initial.tf ? initial.tf : defaultTf(state.histogram);
  tfEditor.setTf(tf);
  if (!info) return;
  const [lo, hi] = info.value_range;
  for (const id of ["iso", "level"]) Object.assign($(id), { min: lo, max: hi });
  $("window").min = (hi - lo) / 1000;
  $("window").max = 2 * (hi - lo);
  if (!(fromLink && initial.iso !== undefined)) state.iso = lo + (tf.opacity[1]?.[0] ?? 0.5) * (hi - lo);
  $("iso").value = state.iso;
  $("iso-out").textContent = fmt(state.iso);
  slices.setDataset(state.dataset, info);
  const wl = fromLink && initial.wl ? initial.wl : [hi - lo, (hi + lo) / 2];
  [slices.window, slices.level] = wl;
  $("window").value = wl[0];
  $("level").value = wl[1];
  slices.centre = fromLink && initial.slice ? [...initial.slice] : [0, 0, 0];
  slices.clampCentre();
  $("info").textContent = `${info.id}\n${info.dims.join(" × ")} ${info.dtype}\n` +
    `levels ${info.levels.length}, values ${info.value_range.map(fmt).join(" … ")}`;
}
const fmt = (v) => String(+Number(v).toPrecision(5));

function connect() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${location.pathname.replace(/[^/]*$/, "")}api/v1/stream`;
  const ws = new WebSocket(url);
  ws.binaryType = "arraybuffer";
  state.ws = ws;
  ws.onopen = () => {
    state.retry = 0;
    send(msg.hello(token));
  };
  ws.onmessage = (ev) => (typeof ev.data === "string" ? onText(JSON.parse(ev.data)) : onFrame(ev.data));
  ws.onclose = () => {
    state.connected = false;
    state.welcome = null;
    const delay = Math.min(5000, 250 * 2 ** state.retry++);
    statusLine.textContent = `disconnected; reconnecting in ${(delay / 1000).toFixed(1)} s`;
    setTimeout(() => start(false).catch(() => setTimeout(connect, delay)), delay);
  };
}

function onText(m) {
  switch (m.type) {
    case "welcome":
      state.connected = true;
      state.welcome = m;
      noteUnsupported();
      sendViewport(true);
      send(msg.options({ quality: { moving: 60, still: 90 }, still_format: "png" }));
      sendOptions();
      send(msg.tf(tfEditor.tf(), nextId()));
      send(msg.camera(state.camera.toJSON(), nextId(), false));
      if (state.dataset) send(msg.open(state.dataset, nextId()));
      break;
    case "opened":
      break;
    case "stats":
      state.stats = m;
      drawOverlay();
      break;
    case "error":
      state.errors.push(m);
      statusLine.textContent = `${m.code}: ${m.message}`;
      break;
  }
}

async function onFrame(data) {
  let f;
  try {
    f = decodeFrame(data);
  } catch (e) {
    state.errors.push({ code: "frame", message: e.message });
    return;
  }
  const h = f.header;
  send(msg.ack(h.seq));
  const t0 = state.sent.get(h.input);
  if (t0 !== undefined) {
    state.latencyMs = performance.now() - t0;
    state.sent.delete(h.input);
  }
  const bmp = await createImageBitmap(new Blob([f.payload], { type: mimeType(h.codec) }));
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(bmp, 0, 0, view.width, view.height);
  bmp.close?.();
  state.frames++;
  state.last = h;
  const now = performance.now();
  state.frameTimes.push(now);
  while (state.frameTimes.length && now - state.frameTimes[0] > 1000) state.frameTimes.shift();
  drawOverlay();
}

function mib(b) { return `${(b / 1048576).toFixed(1)} MiB`; }
function drawOverlay() {
  const h = state.last, s = state.stats;
  const lines = [
    `${state.frameTimes.length} fps   latency ${state.latencyMs.toFixed(0)} ms`,
    h ? `pass ${h.pass}${h.converged ? "  converged" : h.moving ? "  moving" : ""}   ${h.width}×${h.height} ${h.codec}` : "",
  ];
  if (s) {
    lines.push(`working set ${s.working_set_bricks} bricks (${mib(s.working_set_bytes)})`);
    if (s.cache) {
      const n = s.cache.hits + s.cache.misses;
      lines.push(`cache ${mib(s.cache.bytes)}  hit ${n ? ((100 * s.cache.hits) / n).toFixed(0) : "-"}%`);
    }
  }
  overlay.textContent = lines.filter(Boolean).join("\n");
}

// 3D view interaction.
let drag = null;
view.addEventListener("contextmenu", (e) => e.preventDefault());
view.addEventListener("pointerdown", (e) => {
  drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
  view.setPointerCapture?.(e.pointerId);
});
view.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX;
  drag.y = e.clientY;
  if (drag.pan) state.camera.pan(dx, dy, view.clientHeight);
  else state.camera.orbit(dx, dy);
  sendCamera(true);
});
const endDrag = () => {
  if (!drag) return;
  drag = null;
  sendCamera(true); // the server sharpens once updates stop
};
view.addEventListener("pointerup", endDrag);
view.addEventListener("pointercancel", endDrag);
view.addEventListener("wheel", (e) => {
  e.preventDefault();
  state.camera.zoom(Math.exp(e.deltaY * 0.001));
  sendCamera(true);
}, { passive: false });

// Panel.
const optionsChanged = () => { sendOptions(); noteUnsupported(); viewChanged(); };
$("reset").addEventListener("click", () => {
  state.camera.reset();
  sendCamera(false);
});
$("shading").checked = state.shading;
$("shading").addEventListener("change", (e) => { state.shading = e.target.checked; optionsChanged(); });
$("jitter").checked = state.jitter;
$("jitter").addEventListener("change", (e) => { state.jitter = e.target.checked; optionsChanged(); });
$("mode").value = state.mode;
$("mode").addEventListener("change", (e) => { state.mode = e.target.value; optionsChanged(); });
$("iso").addEventListener("input", (e) => {
  state.iso = Number(e.target.value);
  $("iso-out").textContent = fmt(state.iso);
  if (state.mode === "iso") optionsChanged();
  else viewChanged();
});
$("dataset").addEventListener("change", async (e) => {
  state.dataset = e.target.value;
  state.crop = [...FULL_CROP];
  syncCrop();
  await prepareDataset(false);
  send(msg.open(state.dataset, nextId()));
  send(msg.tf(tfEditor.tf(), nextId()));
  optionsChanged();
});
for (const name of Object.keys(PRESETS)) {
  const o = document.createElement("option");
  o.value = o.textContent = name;
  $("preset").appendChild(o);
}
$("preset").addEventListener("change", (e) => {
  const name = e.target.value;
  if (name) tfEditor.setPreset(name);
  $("preset").value = name;
});

// Crop: a pair of sliders per axis, kept ordered.
const cropInputs = [...document.querySelectorAll(".crop")].map((row) => [...row.querySelectorAll("input")]);
function syncCrop() {
  cropInputs.forEach(([lo, hi], a) => { lo.value = state.crop[a]; hi.value = state.crop[a + 3]; });
}
cropInputs.forEach(([lo, hi], a) => {
  const onInput = (which) => {
    let l = Number(lo.value), h = Number(hi.value);
    if (l > h) { if (which === lo) h = l; else l = h; }
    state.crop[a] = l;
    state.crop[a + 3] = h;
    syncCrop();
    optionsChanged();
  };
  lo.addEventListener("input", () => onInput(lo));
  hi.addEventListener("input", () => onInput(hi));
});
syncCrop();

// Clip: one plane, its normal a world axis or the view direction at the time it was chosen.
function clipNormal() {
  const axis = $("clip-axis").value, sign = $("clip-flip").checked ? -1 : 1;
  const n = axis === "view" ? state.camera.frame().back.map((v) => -v) : [axis === "x" ? 1 : 0, axis === "y" ? 1 : 0, axis === "z" ? 1 : 0];
  return n.map((v) => sign * v);
}
function clipChanged(recompute) {
  if (!$("clip-on").checked) state.clip = null;
  else state.clip = { normal: recompute || !state.clip ? clipNormal() : state.clip.normal, offset: Number($("clip-offset").value) };
  optionsChanged();
}
if (state.clip) {
  $("clip-on").checked = true;
  $("clip-offset").value = state.clip.offset;
  const n = state.clip.normal, axis = ["x", "y", "z"].find((_, i) => Math.abs(n[i]) === 1 && Math.hypot(...n) === 1);
  if (axis) {
    $("clip-axis").value = axis;
    $("clip-flip").checked = n[["x", "y", "z"].indexOf(axis)] < 0;
  }
}
$("clip-on").addEventListener("change", () => clipChanged(true));
$("clip-axis").addEventListener("change", () => clipChanged(true));
$("clip-flip").addEventListener("change", () => clipChanged(true));
$("clip-offset").addEventListener("input", () => clipChanged(false));

// Window and level of the slice views.
for (const id of ["window", "level"])
  $(id).addEventListener("input", () => {
    slices.window = Number($("window").value);
    slices.level = Number($("level").value);
    viewChanged();
  });

// Save image: the converged frame of this view at the chosen size, from POST /api/v1/render.
const outSize = () => [1, 2].map((i) => Math.max(16, Math.min(8192, Math.round(Number($(i === 1 ? "out-w" : "out-h").value) || 512))));
$("save-image").addEventListener("click", async () => {
  const [w, h] = outSize();
  const body = state.renderBody(w, h);
  const missing = modesUnsupported(modeFields(false), state.caps.render);
  if (missing.length) { statusLine.textContent = `this server does not render ${missing.join(", ")}`; return; }
  try {
    const blob = await api.render(body);
    state.saved = { body, bytes: blob.size };
    download(blob, `gridleap-${state.dataset}-${w}x${h}.png`);
  } catch (e) {
    statusLine.textContent = String(e.message || e);
  }
});

// Make movie: an orbit from this view, or the recorded keyframes, as a server-side batch job.
function updateKeyCount() { $("key-count").textContent = `${state.keys.length} key${state.keys.length === 1 ? "" : "s"}`; }
$("record-key").addEventListener("click", () => { state.keys.push(state.camera.toJSON()); updateKeyCount(); });
$("clear-keys").addEventListener("click", () => { state.keys = []; updateKeyCount(); });
state.movieJob = () => {
  const [w, h] = outSize();
  const frames = Math.max(2, Math.min(3600, Math.round(Number($("movie-frames").value) || 36)));
  let path;
  if ($("movie-path").value === "keyframes" && state.keys.length >= 2) {
    const k = state.keys.length;
    path = { keyframes: state.keys.map((c, i) => ({ frame: Math.round((i * (frames - 1)) / (k - 1)), eye: c.eye, target: c.target, up: c.up, fov_y: c.fov_y })) };
  } else {
    // camera.js's orbit about y is batch's orbit about axis [0, 1, 0]: azimuth and elevation agree.
    const deg = (r) => (r * 180) / Math.PI, cam = state.camera;
    path = { orbit: { frames, axis: [0, 1, 0], start: deg(cam.azimuth), elevation: Math.max(-89, Math.min(89, deg(cam.elevation))),
      distance: cam.distance, target: [...cam.target], fov_y: cam.fov_y } };
  }
  const job = { dataset: state.dataset, width: w, height: h, format: "png", tf: tfEditor.tf(), options: { shading: state.shading }, camera_path: path };
  const modes = modeFields(false);
  Object.assign(job.options, pick(modes, state.caps.jobOptions));
  Object.assign(job, pick(modes, new Set([...state.caps.job].filter((k) => !state.caps.jobOptions.has(k)))));
  return job;
};
$("make-movie").addEventListener("click", async () => {
  const out = $("movie-status");
  try {
    const missing = modesUnsupported(modeFields(false), new Set([...state.caps.job, ...state.caps.jobOptions]));
    if (missing.length) throw new Error(`this server's jobs do not take ${missing.join(", ")}`);
    const job = state.movieJob();
    let st = await api.submitJob(job);
    state.movie = { id: st.id, status: st };
    while (st.state === "queued" || st.state === "running") {
      out.textContent = `movie ${st.id}: ${st.state} ${st.frames_done}/${st.frames_total} frames`;
      await new Promise((r) => setTimeout(r, 250));
      st = await api.job(st.id);
      state.movie.status = st;
    }
    if (st.state !== "done") throw new Error(`movie ${st.id} failed: ${st.error || st.state}`);
    out.textContent = `movie ${st.id}: ${st.frames_total} frames${st.mp4 ? ", MP4" : ""}`;
    const zip = await api.jobFile(st.id, "frames.zip");
    state.movie.zipBytes = zip.size;
    download(zip, `gridleap-${state.dataset}-frames.zip`);
    if (st.mp4) download(await api.jobFile(st.id, "frames.mp4"), `gridleap-${state.dataset}.mp4`);
  } catch (e) {
    out.textContent = String(e.message || e);
    if (state.movie) state.movie.error = String(e.message || e);
  }
});

$("copy-link").addEventListener("click", () => {
  const link = location.href.replace(/#.*$/, "") + formatHash(state.viewState());
  navigator.clipboard?.writeText(link).catch(() => {});
  statusLine.textContent = "link copied";
});

let resizeTimer = 0;
new ResizeObserver(() => {
  clearTimeout(resizeTimer);
  resizeTimer = setTimeout(() => {
    sendViewport();
    drawTriad($("triad"), state.camera.frame());
    viewChanged();
  }, 100);
}).observe(view);

async function start(first) {
  await loadDatasets();
  if (first) {
    await loadCapabilities();
    await prepareDataset(initial.dataset === state.dataset);
    drawTriad($("triad"), state.camera.frame());
    viewChanged();
  }
  connect();
}
start(true).catch((e) => {
  statusLine.textContent = String(e.message || e);
  setTimeout(() => location.reload(), 2000);
});
