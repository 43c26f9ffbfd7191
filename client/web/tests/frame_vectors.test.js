// The proto/ frame test vectors decoded by the web client's decoder (node's test runner).
import { test } from "node:test";
import assert from "node:assert/strict";
import { readdirSync, readFileSync } from "node:fs";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { decodeFrame, FrameError } from "../protocol.js";

const dir = join(dirname(fileURLToPath(import.meta.url)), "..", "..", "..", "proto", "vectors");
const vectors = readdirSync(dir).filter((f) => f.endsWith(".bin"));

test("there are good and bad vectors", () => {
  assert.ok(vectors.length >= 12, `only ${vectors.length} vectors`);
});

for (const name of vectors) {
  test(`vector ${name}`, () => {
    const bytes = readFileSync(join(dir, name));
    const want = JSON.parse(readFileSync(join(dir, name.replace(/\.bin$/, ".json")), "utf8"));
    if (want.error) {
      assert.throws(() => decodeFrame(bytes), (e) => e instanceof FrameError && e.field === want.error);
      return;
    }
    const { header, payload } = decodeFrame(bytes);
    for (const [k, v] of Object.entries(want.header)) assert.deepEqual(header[k], v, k);
    assert.equal(Buffer.from(payload).toString("hex"), want.payload_hex);
  });
}
