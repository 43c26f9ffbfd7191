// The three orthogonal slice views (rendering model §11): each is a slice render (POST
// /api/v1/render with `slice`) of the plane through the shared centre point, normal to one
// world axis. The wheel moves a view's plane by one voxel, a click centres the other two views
// on the point clicked; the image shows the values in grey between level − window/2 and
// level + window/2 (the TF's range). Images are drawn 1:1 on the canvas (its device pixels are
// the render's size); the cross-hairs go on a canvas of their own above it.

// Per view: the axis it is normal to, and the world axes along its image's right and up.
export const AXES = { 2: { right: 0, up: 1 }, 1: { right: 0, up: 2 }, 0: { right: 1, up: 2 } };

const unit = (a) => [0, 1, 2].map((i) => (i === a ? 1 : 0));

// The volume's world box (model §1): half extents, the largest side 1.
export function halfExtents(info) {
  const p = info.dims.map((n, i) => n * (info.spacing?.[i] ?? 1));
  const m = Math.max(...p);
  return p.map((v) => v / (2 * m));
}

// The slice of view `axis` through `centre` for a W × H image: the whole box fits.
export function slicePlane(info, axis, centre, W, H) {
  const half = halfExtents(info), { right, up } = AXES[axis];
  const width = Math.max(2 * half[right], (2 * half[up] * W) / H);
  const origin = [0, 0, 0];
  origin[axis] = centre[axis];
  return { origin, right: unit(right), up: unit(up), width };
}

// The world point under pixel (px, py) of that slice (§11, §4's orthographic x', y').
export function slicePoint(plane, W, H, px, py) {
  const x = ((2 * (px + 0.5)) / W - 1) * (plane.width / 2);
  const y = (1 - (2 * (py + 0.5)) / H) * ((plane.width * H) / W / 2);
  return plane.origin.map((o, i) => o + x * plane.right[i] + y * plane.up[i]);
}

export function sliceTf(window, level) {
  return { range: [level - window / 2, level + window / 2], colors: [[0, 0, 0, 0], [1, 1, 1, 1]], opacity: [[0, 1], [1, 1]] };
}

export class SliceViews {
  // render(body, signal) -> Promise<Blob>; onCentre(centre) after a wheel or click moved it.
  constructor(root, render, onCentre) {
    this.render = render;
    this.onCentre = onCentre;
    this.info = null;
    this.dataset = "";
    this.centre = [0, 0, 0];
    this.window = 1;
    this.level = 0.5;
    this.enabled = true; // false where the server renders no slices
    this.views = [...root.querySelectorAll(".slice")].map((el) => ({
      el, axis: Number(el.dataset.axis), image: el.querySelector(".slice-image"), marks: el.querySelector(".slice-marks"),
      seq: 0, shown: 0, abort: null, request: null, drawn: null,
    }));
    for (const v of this.views) {
      v.image.addEventListener("wheel", (e) => {
        e.preventDefault();
        this.step(v.axis, Math.sign(e.deltaY));
      }, { passive: false });
      v.image.addEventListener("click", (e) => {
        const r = v.image.getBoundingClientRect();
        const px = ((e.clientX - r.left) / r.width) * v.image.width, py = ((e.clientY - r.top) / r.height) * v.image.height;
        this.centreOn(v, px, py);
      });
    }
  }

  setDataset(dataset, info) {
    this.dataset = dataset;
    this.info = info;
  }

  // The size a view renders at: its canvas's CSS size in device pixels.
  size(v) {
    const dpr = window.devicePixelRatio || 1;
    return [Math.max(1, Math.round(v.image.clientWidth * dpr)), Math.max(1, Math.round(v.image.clientHeight * dpr))];
  }

  clampCentre() {
    const half = halfExtents(this.info);
    this.centre = this.centre.map((c, i) => Math.min(half[i], Math.max(-half[i], c)));
  }

  step(axis, dir) {
    if (!this.info) return;
    const half = halfExtents(this.info);
    this.centre[axis] += (dir * 2 * half[axis]) / this.info.dims[axis];
    this.clampCentre();
    this.onCentre(this.centre);
    this.update();
  }

  centreOn(v, px, py) {
    if (!this.info) return;
    const [W, H] = this.size(v);
    const p = slicePoint(slicePlane(this.info, v.axis, this.centre, W, H), W, H, px, py);
    const { right, up } = AXES[v.axis];
    this.centre[right] = p[right];
    this.centre[up] = p[up];
    this.clampCentre();
    this.onCentre(this.centre);
    this.update();
  }

  request(v) {
    const [W, H] = this.size(v);
    return {
      dataset: this.dataset, width: W, height: H, format: "png",
      tf: sliceTf(this.window, this.level), slice: slicePlane(this.info, v.axis, this.centre, W, H),
    };
  }

  // Renders every view whose request changed; the newest answer of each wins.
  update() {
    if (!this.info || !this.dataset) return;
    for (const v of this.views) {
      const body = this.request(v);
      const key = JSON.stringify(body);
      if (key === v.request) { this.drawMarks(v); continue; }
      v.request = key;
      if (!this.enabled) { this.drawMarks(v); continue; }
      v.abort?.abort();
      const ctl = (v.abort = new AbortController());
      const seq = ++v.seq;
      this.render(body, ctl.signal).then(async (blob) => {
        const bmp = await createImageBitmap(blob);
        if (seq < v.shown) return;
        v.shown = seq;
        v.image.width = body.width;
        v.image.height = body.height;
        v.image.getContext("2d").drawImage(bmp, 0, 0);
        bmp.close?.();
        v.drawn = body;
        this.drawMarks(v);
      }).catch((e) => { if (e.name !== "AbortError") v.error = String(e.message || e); });
    }
  }

  // Cross-hairs where the other two planes cut this one.
  drawMarks(v) {
    const [W, H] = this.size(v);
    v.marks.width = W;
    v.marks.height = H;
    const g = v.marks.getContext("2d");
    g.clearRect(0, 0, W, H);
    if (!this.enabled) {
      g.fillStyle = "#888";
      g.font = `${Math.round(12 * (window.devicePixelRatio || 1))}px system-ui, sans-serif`;
      g.textAlign = "center";
      g.fillText("this server renders no slices", W / 2, H / 2);
      return;
    }
    if (!this.info) return;
    const plane = slicePlane(this.info, v.axis, this.centre, W, H);
    const { right, up } = AXES[v.axis];
    const x = (this.centre[right] / (plane.width / 2) + 1) * (W / 2);
    const y = (1 - this.centre[up] / ((plane.width * H) / W / 2)) * (H / 2);
    g.strokeStyle = "rgba(255, 210, 74, 0.7)";
    g.lineWidth = 1;
    g.beginPath();
    g.moveTo(x, 0); g.lineTo(x, H);
    g.moveTo(0, y); g.lineTo(W, y);
    g.stroke();
  }
}
