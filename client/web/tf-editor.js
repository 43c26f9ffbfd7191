// Transfer-function editor: opacity points over the dataset's histogram (log counts) in the upper
// part of the canvas, colour points on the strip along its bottom. In either part a click adds a
// point, a drag moves it, a double-click or right-click removes it; clicking a colour point
// selects it, and the colour picker then sets its colour. Presets replace the colour points.
// Emits the rendering model's TF JSON: {colors: [[s,r,g,b]...], opacity: [[s,a]...]}.

export const PRESETS = {
  grey: [[0, 0, 0, 0], [1, 1, 1, 1]],
  hot: [[0, 0, 0, 0], [0.35, 0.9, 0, 0], [0.7, 1, 0.85, 0], [1, 1, 1, 1]],
  viridis: [[0, 0.267, 0.005, 0.329], [0.25, 0.229, 0.322, 0.546], [0.5, 0.128, 0.567, 0.551],
            [0.75, 0.369, 0.789, 0.383], [1, 0.993, 0.906, 0.144]],
  "cool-warm": [[0, 0.23, 0.299, 0.754], [0.5, 0.865, 0.865, 0.865], [1, 0.706, 0.016, 0.15]],
  bone: [[0, 0, 0, 0], [0.375, 0.319, 0.319, 0.444], [0.75, 0.652, 0.777, 0.777], [1, 1, 1, 1]],
};

const STRIP = 18; // CSS pixels of the colour strip at the bottom
const HIT = 10; // pick radius, CSS pixels

// Piecewise linear through sorted points [[s, ...values]], held past the ends.
export function interpolate(points, s) {
  if (s <= points[0][0]) return points[0].slice(1);
  const last = points[points.length - 1];
  if (s >= last[0]) return last.slice(1);
  for (let i = 1; i < points.length; i++) {
    const [s1] = points[i];
    if (s <= s1) {
      const s0 = points[i - 1][0], w = s1 > s0 ? (s - s0) / (s1 - s0) : 1;
      return points[i].slice(1).map((v, k) => points[i - 1][k + 1] * (1 - w) + v * w);
    }
  }
  return last.slice(1);
}

export function toHex([r, g, b]) {
  return "#" + [r, g, b].map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, "0")).join("");
}
export function fromHex(hex) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex);
  return m ? [1, 2, 3].map((i) => parseInt(m[i], 16) / 255) : null;
}

const sortPoints = (pts) => pts.map((p) => [...p]).sort((a, b) => a[0] - b[0]);

export class TfEditor {
  // picker: an <input type="color"> that edits the selected colour point.
  constructor(canvas, picker, onChange) {
    this.canvas = canvas;
    this.picker = picker;
    this.onChange = onChange;
    this.histogram = null;
    this.colors = PRESETS.grey.map((p) => [...p]);
    this.opacity = [[0, 0], [1, 1]];
    this.drag = null; // {kind: "opacity"|"color", i}
    this.selected = -1; // colour point the picker edits
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", () => { this.drag = null; });
    canvas.addEventListener("dblclick", (e) => this.remove(e));
    canvas.addEventListener("contextmenu", (e) => { e.preventDefault(); this.remove(e); });
    picker?.addEventListener("input", () => this.setSelectedColor(picker.value));
    this.draw();
  }

  tf() {
    return { colors: this.colors.map((p) => [...p]), opacity: this.opacity.map((p) => [...p]) };
  }

  // Replaces both curves (a TF from the URL or a default); no change event.
  setTf(tf, silent = true) {
    if (Array.isArray(tf.colors) && tf.colors.length) this.colors = sortPoints(tf.colors);
    if (Array.isArray(tf.opacity) && tf.opacity.length) this.opacity = sortPoints(tf.opacity);
    this.selected = Math.min(this.selected, this.colors.length - 1);
    if (silent) this.draw();
    else this.changed();
  }

  setPreset(name) {
    if (!(name in PRESETS)) return;
    this.colors = PRESETS[name].map((p) => [...p]);
    this.selected = -1;
    this.changed();
  }

  setOpacity(points) {
    this.opacity = sortPoints(points);
    this.changed();
  }

  setSelectedColor(hex) {
    const rgb = fromHex(hex);
    if (!rgb || this.selected < 0) return;
    this.colors[this.selected] = [this.colors[this.selected][0], ...rgb];
    this.changed();
  }

  select(i) {
    this.selected = i;
    if (this.picker && i >= 0) this.picker.value = toHex(this.colors[i].slice(1));
    this.draw();
  }

  setHistogram(h) {
    this.histogram = h;
    this.draw();
  }

  changed() {
    this.draw();
    this.onChange(this.tf());
  }

  geom() {
    const r = this.canvas.getBoundingClientRect();
    return { r, plotH: Math.max(1, r.height - STRIP) };
  }

  // Where the pointer is: s, the opacity it points at, and whether it is on the colour strip.
  pos(e) {
    const { r, plotH } = this.geom();
    const y = e.clientY - r.top;
    const s = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width));
    return { s, a: Math.min(1, Math.max(0, 1 - y / plotH)), strip: y > plotH };
  }

  nearest(e, strip) {
    const { r, plotH } = this.geom();
    const x = e.clientX - r.left, y = e.clientY - r.top;
    let best = -1, bestD = HIT;
    if (strip) {
      this.colors.forEach(([s], i) => {
        const d = Math.abs(s * r.width - x);
        if (d < bestD) { best = i; bestD = d; }
      });
    } else {
      this.opacity.forEach(([s, a], i) => {
        const d = Math.hypot(s * r.width - x, (1 - a) * plotH - y);
        if (d < bestD) { best = i; bestD = d; }
      });
    }
    return best;
  }

  down(e) {
    if (e.button !== 0) return;
    const p = this.pos(e);
    let i = this.nearest(e, p.strip);
    if (p.strip) {
      if (i < 0) {
        this.colors.push([p.s, ...interpolate(this.colors, p.s)]);
        this.colors.sort((a, b) => a[0] - b[0]);
        i = this.colors.findIndex((c) => c[0] === p.s);
        this.changed();
      }
      this.select(i);
      this.drag = { kind: "color", i };
    } else {
      if (i < 0) {
        this.opacity.push([p.s, p.a]);
        this.opacity.sort((a, b) => a[0] - b[0]);
        i = this.nearest(e, false);
        this.changed();
      }
      this.drag = { kind: "opacity", i };
    }
    this.canvas.setPointerCapture?.(e.pointerId);
  }

  move(e) {
    if (!this.drag || this.drag.i < 0) return;
    const p = this.pos(e);
    const pts = this.drag.kind === "color" ? this.colors : this.opacity;
    const i = this.drag.i;
    const lo = i > 0 ? pts[i - 1][0] : 0, hi = i < pts.length - 1 ? pts[i + 1][0] : 1;
    const s = Math.min(hi, Math.max(lo, p.s));
    if (this.drag.kind === "color") this.colors[i] = [s, ...this.colors[i].slice(1)];
    else this.opacity[i] = [s, p.a];
    this.changed();
  }

  remove(e) {
    const strip = this.pos(e).strip;
    const pts = strip ? this.colors : this.opacity;
    const i = this.nearest(e, strip);
    if (i >= 0 && pts.length > 1) {
      pts.splice(i, 1);
      if (strip) this.selected = -1;
      this.changed();
    }
  }

  draw() {
    const c = this.canvas, g = c.getContext("2d");
    const w = (c.width = c.clientWidth || 300), h = (c.height = c.clientHeight || 140);
    const plotH = Math.max(1, h - STRIP);
    g.fillStyle = "#111";
    g.fillRect(0, 0, w, h);
    const grad = g.createLinearGradient(0, 0, w, 0);
    for (const [s, ...rgb] of this.colors) grad.addColorStop(Math.min(1, Math.max(0, s)), toHex(rgb));
    g.fillStyle = grad;
    g.fillRect(0, plotH + 4, w, STRIP - 4);
    if (this.histogram) {
      const counts = this.histogram.counts;
      const max = Math.max(1, ...counts.map((n) => Math.log1p(n)));
      g.fillStyle = "rgba(160,160,160,0.45)";
      const bw = w / counts.length;
      counts.forEach((n, i) => {
        const bh = (Math.log1p(n) / max) * (plotH - 2);
        g.fillRect(i * bw, plotH - bh, Math.max(1, bw), bh);
      });
    }
    g.strokeStyle = "#ffd24a";
    g.lineWidth = 2;
    g.beginPath();
    const pts = this.opacity;
    g.moveTo(0, (1 - pts[0][1]) * plotH);
    for (const [s, a] of pts) g.lineTo(s * w, (1 - a) * plotH);
    g.lineTo(w, (1 - pts[pts.length - 1][1]) * plotH);
    g.stroke();
    g.fillStyle = "#ffd24a";
    for (const [s, a] of pts) {
      g.beginPath();
      g.arc(s * w, (1 - a) * plotH, 4, 0, 2 * Math.PI);
      g.fill();
    }
    // Colour points: triangles on the strip, the selected one outlined.
    this.colors.forEach(([s, ...rgb], i) => {
      const x = s * w;
      g.beginPath();
      g.moveTo(x, plotH + 2);
      g.lineTo(x - 6, h - 1);
      g.lineTo(x + 6, h - 1);
      g.closePath();
      g.fillStyle = toHex(rgb);
      g.fill();
      g.strokeStyle = i === this.selected ? "#ffd24a" : "#888";
      g.lineWidth = i === this.selected ? 2 : 1;
      g.stroke();
    });
  }
}

// The TF a dataset opens with, from its histogram, so the first picture shows structure rather
// than a fog of every voxel: the background is the most populous bin when it lies in the lowest
// tenth of the range (air, padding) together with every bin below it; over the remaining voxels
// the opacity ramps from 0 at their 60th percentile to 0.5 at their 99th, and the colours run
// from a dark red-brown through skin tones to white over the same span.
export function defaultTf(histogram) {
  const counts = histogram?.counts;
  if (!Array.isArray(counts) || counts.length < 2) return { colors: PRESETS.grey, opacity: [[0, 0], [1, 1]] };
  const n = counts.length;
  let peak = 0;
  counts.forEach((c, i) => { if (c > counts[peak]) peak = i; });
  const first = peak < Math.ceil(n / 10) ? peak + 1 : 0;
  const total = counts.slice(first).reduce((a, b) => a + b, 0);
  const percentile = (q) => {
    let acc = 0;
    for (let i = first; i < n; i++) {
      acc += counts[i];
      if (acc >= q * total) return (i + 0.5) / n;
    }
    return 1;
  };
  let lo = total > 0 ? percentile(0.6) : first / n, hi = total > 0 ? percentile(0.99) : 1;
  if (!(hi > lo)) hi = Math.min(1, lo + 1 / n);
  if (!(hi > lo)) lo = hi - 1 / n;
  const mid = (lo + hi) / 2;
  return {
    colors: [[0, 0, 0, 0], [lo, 0.45, 0.18, 0.12], [mid, 0.9, 0.62, 0.48], [hi, 1, 0.96, 0.9], [1, 1, 1, 1]],
    opacity: [[0, 0], [lo, 0], [hi, 0.5], [1, 0.5]],
  };
}
