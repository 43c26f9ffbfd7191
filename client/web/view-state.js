// The whole view in the URL's hash, so a copied link restores it exactly: dataset, camera (the
// orbit's numbers), TF (JSON), shading, mode and iso value, crop box, clip plane, jitter, and the
// slice views' centre and window/level. Numbers are written in full (JavaScript's shortest
// round-trip form), so a restored view sends the server the very same scene.
//
//   #dataset=ID&cam=AZ,EL,DIST,TX,TY,TZ,FOV&tf={JSON}&shading=0|1&mode=dvr|mip|minip|iso&iso=V
//    &crop=U0X,U0Y,U0Z,U1X,U1Y,U1Z&clip=NX,NY,NZ,D (absent: no plane)&jitter=0|1
//    &slice=X,Y,Z&wl=WINDOW,LEVEL&token=T

export const MODES = ["dvr", "mip", "minip", "iso"];

const nums = (s, n) => {
  if (typeof s !== "string") return null;
  const v = s.split(",").map(Number);
  return v.length === n && v.every(Number.isFinite) ? v : null;
};

// What the hash says; absent or malformed fields are left out (the page keeps its defaults).
export function parseHash(hash) {
  const p = new URLSearchParams(hash.replace(/^#/, ""));
  const out = {};
  if (p.get("token")) out.token = p.get("token");
  if (p.get("dataset")) out.dataset = p.get("dataset");
  const cam = nums(p.get("cam"), 7);
  if (cam) out.cam = cam;
  if (p.get("tf")) {
    try {
      const tf = JSON.parse(p.get("tf"));
      if (tf && Array.isArray(tf.colors) && Array.isArray(tf.opacity)) out.tf = tf;
    } catch { /* a broken TF leaves the default */ }
  }
  if (p.has("shading")) out.shading = p.get("shading") === "1";
  if (MODES.includes(p.get("mode"))) out.mode = p.get("mode");
  const iso = nums(p.get("iso"), 1);
  if (iso) out.iso = iso[0];
  const crop = nums(p.get("crop"), 6);
  if (crop && crop.every((u) => u >= 0 && u <= 1) && crop[0] <= crop[3] && crop[1] <= crop[4] && crop[2] <= crop[5])
    out.crop = crop;
  const clip = nums(p.get("clip"), 4);
  if (clip && Math.hypot(clip[0], clip[1], clip[2]) > 0) out.clip = { normal: clip.slice(0, 3), offset: clip[3] };
  if (p.has("jitter")) out.jitter = p.get("jitter") !== "0";
  const slice = nums(p.get("slice"), 3);
  if (slice) out.slice = slice;
  const wl = nums(p.get("wl"), 2);
  if (wl && wl[0] > 0) out.wl = wl;
  return out;
}

// v: {dataset, cam, tf, shading, mode, iso, crop, clip|null, jitter, slice, wl, token?}
export function formatHash(v) {
  const p = new URLSearchParams();
  if (v.token) p.set("token", v.token);
  p.set("dataset", v.dataset);
  p.set("cam", v.cam.join(","));
  p.set("tf", JSON.stringify(v.tf));
  p.set("shading", v.shading ? "1" : "0");
  p.set("mode", v.mode);
  if (v.iso !== undefined && v.iso !== null) p.set("iso", String(v.iso));
  p.set("crop", v.crop.join(","));
  if (v.clip) p.set("clip", [...v.clip.normal, v.clip.offset].join(","));
  p.set("jitter", v.jitter ? "1" : "0");
  if (v.slice) p.set("slice", v.slice.join(","));
  if (v.wl) p.set("wl", v.wl.join(","));
  return "#" + p.toString();
}
