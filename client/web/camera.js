// Orbit camera around a target: drag orbits, shift/right drag pans, the wheel zooms.
// Produces the rendering model's camera JSON ({eye, target, up, fov_y}).

const DEFAULT = { azimuth: 0.6, elevation: 0.35, distance: 2.4, target: [0, 0, 0], fov_y: 30 };

export class OrbitCamera {
  constructor() { this.reset(); }

  reset() {
    this.azimuth = DEFAULT.azimuth;
    this.elevation = DEFAULT.elevation;
    this.distance = DEFAULT.distance;
    this.target = [...DEFAULT.target];
    this.fov_y = DEFAULT.fov_y;
  }

  frame() {
    const ce = Math.cos(this.elevation), se = Math.sin(this.elevation);
    const ca = Math.cos(this.azimuth), sa = Math.sin(this.azimuth);
    const back = [ce * sa, se, ce * ca];           // from target to eye
    const right = [ca, 0, -sa];                    // horizontal, perpendicular to back
    const up = [                                   // back x right, so it tilts with elevation
      back[1] * right[2] - back[2] * right[1],
      back[2] * right[0] - back[0] * right[2],
      back[0] * right[1] - back[1] * right[0],
    ];
    return { back, right, up };
  }

  toJSON() {
    const { back, up } = this.frame();
    const eye = this.target.map((t, i) => t + this.distance * back[i]);
    return { eye, target: [...this.target], up, fov_y: this.fov_y };
  }

  // The orbit as numbers (for the URL): azimuth, elevation, distance, target x y z, fov_y.
  toParams() {
    return [this.azimuth, this.elevation, this.distance, ...this.target, this.fov_y];
  }

  // False (and the camera unchanged) unless p holds 7 finite numbers in range.
  fromParams(p) {
    if (!Array.isArray(p) || p.length !== 7 || !p.every(Number.isFinite)) return false;
    const lim = Math.PI / 2 - 0.01;
    if (Math.abs(p[1]) > lim || p[2] < 0.05 || p[2] > 50 || p[6] <= 0 || p[6] >= 180) return false;
    [this.azimuth, this.elevation, this.distance] = p;
    this.target = p.slice(3, 6);
    this.fov_y = p[6];
    return true;
  }

  orbit(dxPixels, dyPixels) {
    this.azimuth -= dxPixels * 0.01;
    const lim = Math.PI / 2 - 0.01;
    this.elevation = Math.max(-lim, Math.min(lim, this.elevation + dyPixels * 0.01));
  }

  pan(dxPixels, dyPixels, viewHeightPixels) {
    const { right, up } = this.frame();
    const worldPerPixel = (2 * this.distance * Math.tan((this.fov_y * Math.PI) / 360)) / Math.max(1, viewHeightPixels);
    for (let i = 0; i < 3; i++)
      this.target[i] += -dxPixels * worldPerPixel * right[i] + dyPixels * worldPerPixel * up[i];
  }

  zoom(factor) {
    this.distance = Math.max(0.05, Math.min(50, this.distance * factor));
  }
}
