// What the 3D view shows beside the picture, each on a canvas of its own above it (so the view's
// own pixels stay the server's frame): the orientation triad of the world axes as the camera
// sees them, and the colour legend of the TF in data units.
import { interpolate, toHex } from "./tf-editor.js";

const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

// frame: {right, up, back} of the camera (camera.js); the renderer's image right and up.
export function drawTriad(canvas, frame) {
  const dpr = window.devicePixelRatio || 1;
  const w = (canvas.width = Math.round(canvas.clientWidth * dpr)), h = (canvas.height = Math.round(canvas.clientHeight * dpr));
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, w, h);
  const c = [w / 2, h / 2], len = Math.min(w, h) * 0.36;
  const axes = [
    { v: [1, 0, 0], name: "x", colour: "#f55" },
    { v: [0, 1, 0], name: "y", colour: "#5e5" },
    { v: [0, 0, 1], name: "z", colour: "#59f" },
  ];
  // Far axes first, so the nearer ones are drawn over them.
  axes.sort((a, b) => dot(a.v, frame.back) - dot(b.v, frame.back));
  g.font = `${Math.round(11 * dpr)}px system-ui, sans-serif`;
  g.lineWidth = 2 * dpr;
  for (const a of axes) {
    const x = c[0] + dot(a.v, frame.right) * len, y = c[1] - dot(a.v, frame.up) * len;
    g.strokeStyle = g.fillStyle = a.colour;
    g.beginPath();
    g.moveTo(c[0], c[1]);
    g.lineTo(x, y);
    g.stroke();
    g.fillText(a.name, x + 2 * dpr, y - 2 * dpr);
  }
}

const fmt = (v) => {
  const a = Math.abs(v);
  return a !== 0 && (a >= 1e5 || a < 1e-2) ? v.toExponential(1) : String(+v.toPrecision(4));
};

// tf: {colors, opacity, range?}; range: the data values s = 0 and s = 1 stand for.
export function drawLegend(canvas, tf, range) {
  const dpr = window.devicePixelRatio || 1;
  const w = (canvas.width = Math.round(canvas.clientWidth * dpr)), h = (canvas.height = Math.round(canvas.clientHeight * dpr));
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, w, h);
  if (!range) return;
  const [lo, hi] = tf.range || range;
  const barH = Math.round(h * 0.4), pad = 4 * dpr;
  g.fillStyle = "rgba(0,0,0,0.55)";
  g.fillRect(0, 0, w, h);
  // Colour times opacity over a checker-free dark ground: what a thin slab of that value adds.
  for (let x = 0; x < w - 2 * pad; x++) {
    const s = x / (w - 2 * pad - 1);
    const rgb = interpolate(tf.colors, s), a = Math.min(1, interpolate(tf.opacity, s)[0] * 2 + 0.15);
    g.fillStyle = toHex(rgb.map((v) => v * a));
    g.fillRect(pad + x, pad, 1, barH);
  }
  g.fillStyle = "#ddd";
  g.font = `${Math.round(10 * dpr)}px ui-monospace, monospace`;
  g.textBaseline = "top";
  const y = pad + barH + 2 * dpr;
  g.textAlign = "left";
  g.fillText(fmt(lo), pad, y);
  g.textAlign = "center";
  g.fillText(fmt((lo + hi) / 2), w / 2, y);
  g.textAlign = "right";
  g.fillText(fmt(hi), w - pad, y);
}
