// The gridleap web client: one WebSocket stream shown on a canvas, with orbit/pan/zoom, a
// dataset picker, a TF editor over the histogram, shading, an overlay of live figures, and
// reconnection when the server restarts. State for tests is on window.gridleap.
import { decodeFrame, mimeType, msg } from "./protocol.js";
import { OrbitCamera } from "./camera.js";
import { PRESETS, TfEditor } from "./tf-editor.js";

const $ = (id) => document.getElementById(id);
const view = $("view"), overlay = $("overlay"), statusLine = $("status");
const params = new URLSearchParams(location.hash.slice(1) || location.search.slice(1));
const token = params.get("token") || "";
const authHeaders = token ? { Authorization: `Bearer ${token}` } : {};

const state = {
  ws: null, connected: false, welcome: null, dataset: params.get("dataset") || "", info: null,
  camera: new OrbitCamera(), shading: false, nextId: 1, sent: new Map(),
  frames: 0, frameTimes: [], last: null, latencyMs: 0, stats: null, errors: [], retry: 0,
};
window.gridleap = state;

const ctx = view.getContext("2d");
const tfEditor = new TfEditor($("tf"), (tf) => sendTf(tf));

function send(m) {
  if (state.ws && state.ws.readyState === WebSocket.OPEN) state.ws.send(JSON.stringify(m));
}
function nextId() {
  const id = state.nextId++;
  state.sent.set(id, performance.now());
  if (state.sent.size > 256) state.sent.delete(state.sent.keys().next().value);
  return id;
}
// Pointer events can come far faster than frames (and than the server's message rate limit):
// send at most one camera update per animation frame, the newest.
let cameraPending = null;
function sendCamera(moving) {
  const first = cameraPending === null;
  cameraPending = cameraPending === false ? false : moving;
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

async function loadDatasets() {
  const r = await fetch("api/v1/datasets", { headers: authHeaders });
  if (!r.ok) throw new Error(`datasets: HTTP ${r.status}`);
  const list = await r.json();
  const sel = $("dataset");
  sel.innerHTML = "";
  for (const d of list) {
    if (d.error) continue;
    const o = document.createElement("option");
    o.value = d.id;
    o.textContent = `${d.id} (${d.dims.join("×")} ${d.dtype})`;
    sel.appendChild(o);
  }
  if (!state.dataset || !list.some((d) => d.id === state.dataset)) state.dataset = sel.options[0]?.value || "";
  sel.value = state.dataset;
}

async function loadHistogram(id) {
  try {
    const r = await fetch(`api/v1/datasets/${encodeURIComponent(id)}/histogram`, { headers: authHeaders });
    if (r.ok) tfEditor.setHistogram(await r.json());
  } catch (e) { /* the editor works without it */ }
}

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
    setTimeout(() => start().catch(() => setTimeout(connect, delay)), delay);
  };
}

function onText(m) {
  switch (m.type) {
    case "welcome":
      state.connected = true;
      state.welcome = m;
      statusLine.textContent = "";
      sendViewport(true);
      send(msg.options({ shading: state.shading, quality: { moving: 60, still: 90 }, still_format: "png" }));
      send(msg.tf(tfEditor.tf(), nextId()));
      send(msg.camera(state.camera.toJSON(), nextId(), false));
      if (state.dataset) send(msg.open(state.dataset, nextId()));
      break;
    case "opened":
      state.info = m.dataset;
      $("info").textContent = `${m.dataset.id}\n${m.dataset.dims.join(" × ")} ${m.dataset.dtype}\n` +
        `levels ${m.dataset.levels.length}, values ${m.dataset.value_range.map((v) => +v.toPrecision(4)).join(" … ")}`;
      loadHistogram(m.dataset.id);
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

// Interaction.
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
$("reset").addEventListener("click", () => {
  state.camera.reset();
  sendCamera(false);
});
$("shading").addEventListener("change", (e) => {
  state.shading = e.target.checked;
  send(msg.options({ shading: state.shading }));
});
$("dataset").addEventListener("change", (e) => {
  state.dataset = e.target.value;
  send(msg.open(state.dataset, nextId()));
});
for (const name of Object.keys(PRESETS)) {
  const o = document.createElement("option");
  o.value = o.textContent = name;
  $("preset").appendChild(o);
}
$("preset").addEventListener("change", (e) => tfEditor.setPreset(e.target.value));
let resizeTimer = 0;
new ResizeObserver(() => {
  clearTimeout(resizeTimer);
  resizeTimer = setTimeout(sendViewport, 100);
}).observe(view);

async function start() {
  await loadDatasets();
  connect();
}
start().catch((e) => {
  statusLine.textContent = String(e.message || e);
  setTimeout(() => location.reload(), 2000);
});
