// The URL's view state and the default TF, in node: a view written to a hash comes back the
// same, bad fields are dropped, and the default TF of a histogram built for the purpose puts
// its ramp where that histogram's percentiles are.
import { test } from "node:test";
import assert from "node:assert/strict";
import { formatHash, parseHash } from "../view-state.js";
import { defaultTf, interpolate } from "../tf-editor.js";

const view = {
  token: "", dataset: "scan", cam: [0.1 + 0.2, -0.35, 2.4000000000000004, 0, 1e-17, -0.3, 30],
  tf: { colors: [[0, 0, 0, 0], [0.3, 1, 0.5, 0.25]], opacity: [[0, 0], [1 / 3, 0.7]] }, shading: true,
  mode: "iso", iso: 1234.5678901234, crop: [0, 0.25, 0, 1, 1, 0.75], clip: { normal: [0.6, 0, -0.8], offset: -0.125 },
  jitter: false, slice: [0.01, -0.2, 1 / 7], wl: [100.5, 50.25],
};

test("a view comes back from its hash bit for bit", () => {
  const back = parseHash(formatHash(view));
  const { token, ...rest } = view; // an empty token is not written
  assert.deepEqual(back, rest);
  const none = parseHash(formatHash({ ...view, clip: null }));
  assert.equal(none.clip, undefined);
});

test("bad fields are dropped, the rest kept", () => {
  const h = parseHash("#dataset=a&cam=1,2,3&tf={oops&mode=fancy&crop=0.5,0,0,0.2,1,1&clip=0,0,0,1&wl=-1,3&iso=x&jitter=0");
  assert.deepEqual(h, { dataset: "a", jitter: false });
});

test("the default TF ramps over the 60th to 99th percentile of the voxels that are not background", () => {
  const counts = new Array(256).fill(0);
  counts[0] = 100000; // background: the peak, in the lowest tenth
  for (let i = 100; i < 110; i++) counts[i] = 10; // 100 voxels: bin 105 holds the 60th percentile, 109 the 99th
  const tf = defaultTf({ counts, bins: 256 });
  assert.deepEqual(tf.opacity, [[0, 0], [105.5 / 256, 0], [109.5 / 256, 0.5], [1, 0.5]]);
  assert.equal(interpolate(tf.opacity, 0.2)[0], 0);
  // With no background peak (the most populous bin high up), every voxel counts.
  const flat = new Array(10).fill(1);
  flat[9] = 5;
  const t2 = defaultTf({ counts: flat, bins: 10 });
  // 14 voxels: the 60th percentile (8.4) falls in bin 8, the 99th in bin 9.
  assert.deepEqual(t2.opacity[1], [0.85, 0]);
  assert.deepEqual(t2.opacity[2], [0.95, 0.5]);
});
