// What every part of the raycast uses (raycast_body.glsl includes it first): requests to the
// pager through the hash table, the addressing of levels and bricks, the TF table, the rays'
// saved state, the level of detail and the samples it places, a pixel's jitter (rendering
// model section 10), the crop box and clip planes (section 9), and the pool slots' words and
// texels. Expects what raycast_body.glsl expects.

uint mix_hash(uint key) {
  key ^= key >> 16; key *= 0x7feb352du;
  key ^= key >> 15; key *= 0x846ca68bu;
  key ^= key >> 16;
  return key;
}

// Lock-free set insert (design reference 5.3.1): linear probing with compare-and-swap, at most
// MAX_PROBES slots; a request that finds none is dropped and asked again next pass. The table
// has two halves: `base` 0 for every request, hash size for the brick where a ray first lacked
// data, which the pager loads first so that every pass moves some ray forward.
// Returns false when the request was dropped.
bool report_missing(uint key, uint base) {
  uint size = fr.misc.z;
  // The hash scaled to [0, size) by a multiply instead of a modulo: CPU drivers scalarise
  // integer division lane by lane.
  uint h, lo;
  umulExtended(mix_hash(key), size, h, lo);
  for (uint i = 0u; i < MAX_PROBES; ++i) {
    uint s = base + h;
    h = h + 1u == size ? 0u : h + 1u;
    uint cur = hash_table[s];
    if (cur == key) return true;
    if (cur == 0u) {
      uint prev = atomicCompSwap(hash_table[s], 0u, key);
      if (prev == 0u || prev == key) return true;
    }
  }
  return false;
}

ivec3 brick_at(int L, vec3 u) {
  vec3 n = vec3(fr.levels[L].dims.xyz);
  ivec3 bk = ivec3(floor(u * n / float(BRICK)));
  return clamp(bk, ivec3(0), fr.levels[L].grid.xyz - 1);
}

uint page_index(int L, ivec3 bk) {
  ivec4 g = fr.levels[L].grid;
  return uint(g.w) + uint(bk.x + g.x * (bk.y + g.y * bk.z));
}

// Where the ray (origin ou, direction du, both in texture space) leaves brick bk of level L.
float brick_exit(int L, ivec3 bk, vec3 ou, vec3 du) {
  vec3 n = vec3(fr.levels[L].dims.xyz);
  float b = float(BRICK);
  vec3 lo = vec3(bk) * b / n;
  vec3 hi = min(vec3(bk + 1) * b, n) / n;
  vec3 far_plane = mix(lo, hi, greaterThan(du, vec3(0.0)));
  vec3 t = (far_plane - ou) / du;
  t = mix(t, vec3(3.0e38), lessThan(abs(du), vec3(1e-30)));
  return min(t.x, min(t.y, t.z));
}

// The nearest entry (the table has 4096; host: Classify judges emptiness on the same entries).
vec4 tf_lookup(float s) {
  uvec2 e = tf[uint(s * float(TF_ENTRIES - 1u) + 0.5)].xy;
  const uint mask = (1u << TF_RGB_BITS) - 1u;
  vec3 rgb = vec3(uvec3(e.x, e.x >> TF_RGB_BITS, e.x >> (2u * TF_RGB_BITS)) & mask) * (1.0 / float(mask));
  return vec4(rgb, uintBitsToFloat(e.y));
}

// The ray state through a uvec4 view of its buffer (RayState is 3 x 16 bytes).
RayState load_ray(uint idx) {
  uvec4 a = rays4[3u * idx], b = rays4[3u * idx + 1u], c = rays4[3u * idx + 2u];
  RayState r;
  r.color = uintBitsToFloat(a);
  r.k = b.x; r.flags = b.y; r.depth = uintBitsToFloat(b.z); r.lod_sum = uintBitsToFloat(b.w);
  r.samples = c.x; r.t_end = uintBitsToFloat(c.y); r.pad1 = c.z; r.pad2 = c.w;
  return r;
}

void store_ray(uint idx, RayState r) {
  rays4[3u * idx] = floatBitsToUint(r.color);
  rays4[3u * idx + 1u] = uvec4(r.k, r.flags, floatBitsToUint(r.depth), floatBitsToUint(r.lod_sum));
  rays4[3u * idx + 2u] = uvec4(r.samples, floatBitsToUint(r.t_end), r.pad1, r.pad2);
}

// ---- level of detail (rendering model section 12; the host's table: render/level_choice.h) ----
// The level the rule gives at distance t: the coarsest whose reference step is at most
// pixel_error pixels there. The host writes from which t each level applies (orthographic
// frames: 0 or never), so sources whose levels are not 2^L apart choose as the reference does.
int level_at(float t) {
  if ((FRAME_FLAGS & FRAME_FULL_RES) != 0u) return 0;
  int L = 0;
  for (int q = 1; q < int(LEVELS); ++q)
    if (t >= fr.levels[q].lod.x) L = q;
  return L;
}

// Where level L stops being the rule's choice along the ray: bricks and leaps end there.
float level_until(int L) { return fr.levels[L].lod.y; }

// The stride exponent e of level L: its samples lie at the k that are multiples of 2^e.
uint level_stride_log2(int L) { return uint(fr.levels[L].dims.w); }

uint align_up(uint k, uint e) { return ((k + (1u << e) - 1u) >> e) << e; }

// Moves k to the ray's first sample at or past it, the first k' >= k that is a multiple of 2^e
// of the level at t_k' (LevelChoice::next_sample), and returns that level: a leap or brick
// boundary never shifts the samples of a coarse level, so the frame takes the reference's samples.
int settle_sample(inout uint k, float t0, float Delta, float jit) {
  int L = level_at(t0 + (float(k) + jit) * Delta);
  if ((FRAME_FLAGS & FRAME_FULL_RES) != 0u) return L;
  for (int i = 0; i < int(LEVELS); ++i) {
    uint ka = align_up(k, level_stride_log2(L));
    if (ka == k) break;
    k = ka;
    int L2 = level_at(t0 + (float(k) + jit) * Delta);
    if (L2 == L) break;
    L = L2;
  }
  return L;
}

// The index of the first sample past t (at least one past k): where a leap lands. Sample k sits
// at t0 + (k + jit) Delta (jit 0.5 without jitter).
uint sample_past(uint k, float t, float t0, float Delta, float jit) {
  return max(k + 1u, uint(max(ceil((t - t0) / Delta - jit), 0.0)));
}

// MIP, MinIP: acc.r is the extreme of the samples, starting past the end of [0, 1] (MIP -1,
// MinIP 2), so that no test needs to know whether there is one yet.
bool has_extreme(vec4 acc, uint mode) { return mode == MODE_MIP ? acc.r >= 0.0 : acc.r <= 1.0; }

// MIP, MinIP: nothing passes the end of the TF's range (s = 1, MinIP s = 0), so the ray is done.
bool extreme_at_end(vec4 acc, uint mode) {
  return (mode == MODE_MIP || mode == MODE_MINIP) && (mode == MODE_MIP ? acc.r >= 1.0 : acc.r <= 0.0);
}

// Rendering model section 10: the fraction of a step by which a pixel's samples move.
float pixel_jitter(uint x) {
  uint state = x * 747796405u + 2891336453u;
  uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  uint h = (word >> 22u) ^ word;
  return float(h >> 8u) * (1.0 / 16777216.0);
}

// Rendering model section 9: whether the point at texture coordinate uu survives the crop box
// and the clip planes (unused planes have offset 3e38).
bool kept(vec3 uu) {
  if (any(lessThan(uu, md.crop_lo.xyz)) || any(greaterThan(uu, md.crop_hi.xyz))) return false;
  vec3 pw = uu * (2.0 * fr.half_size.xyz) - fr.half_size.xyz;
  for (uint i = 0u; i < MAX_CLIP_PLANES; ++i)
    if (dot(md.clip[i].xyz, pw) > md.clip[i].w) return false;
  return true;
}

#define texel_at(slot_base, local) sample_brick(slot, slot_base, (local) + float(GHOST))

// A slot's words in cell_bits (gridleap_shared.h): its cells, then the span of their extremes
// (MIP, MinIP).
const uint CELL_WORDS = ((BRICK / CELL) * (BRICK / CELL) * (BRICK / CELL) * CELL_BITS + 31u) / 32u;
const uint SLOT_WORDS = CELL_WORDS + 1u;

// The pool slot's first texel in the atlas (the texel buffer's sample_brick ignores it).
vec3 slot_origin(uint slot) {
  ivec4 ps = fr.pool_slots;
  uint sxy = uint(ps.x * ps.y);
  return vec3(float(slot % uint(ps.x)), float((slot / uint(ps.x)) % uint(ps.y)), float(slot / sxy)) * float(ps.w);
}
