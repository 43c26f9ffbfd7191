// Transfer-function editor: opacity points drawn over the dataset's histogram (log counts), and
// colour-map presets. Click adds a point, drag moves it, double-click or right-click removes it.
// Emits the rendering model's TF JSON: {colors: [[s,r,g,b]...], opacity: [[s,a]...]}.

export const PRESETS = {
  grey: [[0, 0, 0, 0], [1, 1, 1, 1]],
  hot: [[0, 0, 0, 0], [0.35, 0.9, 0, 0], [0.7, 1, 0.85, 0], [1, 1, 1, 1]],
  viridis: [[0, 0.267, 0.005, 0.329], [0.25, 0.229, 0.322, 0.546], [0.5, 0.128, 0.567, 0.551],
            [0.75, 0.369, 0.789, 0.383], [1, 0.993, 0.906, 0.144]],
  "cool-warm": [[0, 0.23, 0.299, 0.754], [0.5, 0.865, 0.865, 0.865], [1, 0.706, 0.016, 0.15]],
  bone: [[0, 0, 0, 0], [0.375, 0.319, 0.319, 0.444], [0.75, 0.652, 0.777, 0.777], [1, 1, 1, 1]],
};

export class TfEditor {
  constructor(canvas, onChange) {
    this.canvas = canvas;
    this.onChange = onChange;
    this.histogram = null;
    this.preset = "grey";
    this.opacity = [[0, 0], [1, 1]];
    this.drag = -1;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", () => this.up());
    canvas.addEventListener("dblclick", (e) => this.remove(e));
    canvas.addEventListener("contextmenu", (e) => { e.preventDefault(); this.remove(e); });
    this.draw();
  }

  tf() {
    return { colors: PRESETS[this.preset].map((p) => [...p]), opacity: this.opacity.map((p) => [...p]) };
  }

  setPreset(name) {
    if (!(name in PRESETS)) return;
    this.preset = name;
    this.changed();
  }

  setOpacity(points) {
    this.opacity = points.map((p) => [...p]).sort((a, b) => a[0] - b[0]);
    this.changed();
  }

  setHistogram(h) {
    this.histogram = h;
    this.draw();
  }

  changed() {
    this.draw();
    this.onChange(this.tf());
  }

  pos(e) {
    const r = this.canvas.getBoundingClientRect();
    const s = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width));
    const a = Math.min(1, Math.max(0, 1 - (e.clientY - r.top) / r.height));
    return [s, a];
  }

  nearest(e) {
    const r = this.canvas.getBoundingClientRect();
    let best = -1, bestD = 12;
    this.opacity.forEach(([s, a], i) => {
      const d = Math.hypot(s * r.width - (e.clientX - r.left), (1 - a) * r.height - (e.clientY - r.top));
      if (d < bestD) { best = i; bestD = d; }
    });
    return best;
  }

  down(e) {
    if (e.button !== 0) return;
    let i = this.nearest(e);
    if (i < 0) {
      this.opacity.push(this.pos(e));
      this.opacity.sort((a, b) => a[0] - b[0]);
      i = this.nearest(e);
      this.changed();
    }
    this.drag = i;
    this.canvas.setPointerCapture?.(e.pointerId);
  }

  move(e) {
    if (this.drag < 0) return;
    const [s, a] = this.pos(e);
    const lo = this.drag > 0 ? this.opacity[this.drag - 1][0] : 0;
    const hi = this.drag < this.opacity.length - 1 ? this.opacity[this.drag + 1][0] : 1;
    this.opacity[this.drag] = [Math.min(hi, Math.max(lo, s)), a];
    this.changed();
  }

  up() { this.drag = -1; }

  remove(e) {
    const i = this.nearest(e);
    if (i >= 0 && this.opacity.length > 1) {
      this.opacity.splice(i, 1);
      this.changed();
    }
  }

  draw() {
    const c = this.canvas, g = c.getContext("2d");
    const w = (c.width = c.clientWidth || 300), h = (c.height = c.clientHeight || 120);
    // Colour map along the bottom.
    const grad = g.createLinearGradient(0, 0, w, 0);
    for (const [s, r, gg, b] of PRESETS[this.preset])
      grad.addColorStop(s, `rgb(${Math.round(r * 255)},${Math.round(gg * 255)},${Math.round(b * 255)})`);
    g.fillStyle = "#111";
    g.fillRect(0, 0, w, h);
    g.fillStyle = grad;
    g.fillRect(0, h - 8, w, 8);
    if (this.histogram) {
      const counts = this.histogram.counts;
      const max = Math.max(1, ...counts.map((n) => Math.log1p(n)));
      g.fillStyle = "rgba(160,160,160,0.45)";
      const bw = w / counts.length;
      counts.forEach((n, i) => {
        const bh = (Math.log1p(n) / max) * (h - 10);
        g.fillRect(i * bw, h - 8 - bh, Math.max(1, bw), bh);
      });
    }
    g.strokeStyle = "#ffd24a";
    g.lineWidth = 2;
    g.beginPath();
    const pts = this.opacity;
    g.moveTo(0, (1 - pts[0][1]) * h);
    for (const [s, a] of pts) g.lineTo(s * w, (1 - a) * h);
    g.lineTo(w, (1 - pts[pts.length - 1][1]) * h);
    g.stroke();
    g.fillStyle = "#ffd24a";
    for (const [s, a] of pts) {
      g.beginPath();
      g.arc(s * w, (1 - a) * h, 4, 0, 2 * Math.PI);
      g.fill();
    }
  }
}
