// A slice frame's pixel (rendering model section 11; raycast_body.glsl includes it after
// raycast_common.glsl): one sample on the plane instead of the march.

// Rendering model section 11: a slice pixel is one sample, at the pixel's point u on the plane
// (the march's t = 0: slices have no jitter), so it runs in straight-line code rather than
// through the march, whose loops lavapipe runs for the whole subgroup at least once each
// (docs/benchmarks.md, Modes). Slices classify every brick and cell visible
// (vulkan_classification.cpp, rule All): no leaps. A missing brick is asked for (to the
// first-miss half) and the sample taken from the finest coarser resident level, asking for the
// missing ones between under greedy, as the march does.
void slice_sample(vec3 u, inout vec4 acc, inout uint flags, inout uint nsamp, inout float lod_sum, inout bool missed,
                  inout uint drops) {
  if (any(lessThan(u, vec3(0.0))) || any(greaterThan(u, vec3(1.0)))) return;
  if ((FRAME_FLAGS & FRAME_CUT) != 0u && !kept(u)) return;
  int L = level_at(0.0);
  ivec3 bk = brick_at(L, u);
  uint pi = page_index(L, bk);
  uint ws = page[pi];
  int Ls = L;
  if ((ws & PT_FLAG_MASK) == PT_MISSING) {
    missed = true;
    if (!report_missing(pi + 1u, fr.misc.z)) drops += 1u;
    for (Ls = L + 1; Ls < int(LEVELS); ++Ls) {
      bk = brick_at(Ls, u);
      pi = page_index(Ls, bk);
      ws = page[pi];
      if ((ws & PT_FLAG_MASK) != PT_MISSING) break;
      if ((FRAME_FLAGS & FRAME_GREEDY) != 0u && !report_missing(pi + 1u, 0u)) drops += 1u;
    }
  }
  if (Ls >= int(LEVELS) || (ws & PT_FLAG_MASK) != PT_RESIDENT) {
    flags |= RAY_LEAPT;
    return;
  }
  uint slot = ws & PT_SLOT_MASK;
  uint m2 = fr.image.w + (missed ? 1u : 0u);
  if (slot_use[slot] < m2) atomicMax(slot_use[slot], m2);
  vec3 n = vec3(fr.levels[Ls].dims.xyz);
  vec3 c = clamp(u * n - 0.5, vec3(0.0), n - 1.0);
  vec3 local = clamp(c - vec3(bk) * float(BRICK), vec3(-0.5), vec3(float(BRICK) - 0.5));
  float s = clamp(texel_at(slot_origin(slot), local) * fr.value_map.x + fr.value_map.y, 0.0, 1.0);
  nsamp += 1u;
  lod_sum += float(Ls);
  acc = vec4(tf_lookup(s).rgb, 1.0);
  flags |= RAY_SAMPLED;
}
