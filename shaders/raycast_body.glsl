// Body of the raycast, shared by the atlas-sampling shader variants.
// Expects: FRAME_FLAGS, LEVELS, BRICK, fr, page[], hash_table[], rays4[], out_color[], out_layers[], tf[], slot_use[], cell_bits[],
// cell_tex and page_tex (texel-buffer views of cell_bits[] and page[]),
// counters, and float sample_brick(uint slot, vec3 slot_base, vec3 p): the trilinear value at
// p = local brick coordinate + GHOST (voxel centres at integers) of the brick in `slot`, whose
// first texel sits at slot_base in the atlas.
//
// Its parts, included in this order: raycast_common.glsl (requests, addressing, TF, ray state,
// level of detail, jitter, cuts, slots), raycast_slice.glsl (a slice's one sample per pixel),
// and here main: the march with the rules of emission-absorption, MIP, MinIP and iso, which
// sit in its loop where they run (lavapipe runs a loop body's every statement for the whole
// subgroup, so the loop is written as one), and the pixel's outputs.

#include "raycast_common.glsl"
#include "raycast_slice.glsl"

void main() {
  const uint fflags = FRAME_FLAGS;
  const uint mode = (fflags & FRAME_MODE_MASK) >> FRAME_MODE_SHIFT;
  uint W = fr.image.x, H = fr.image.y;
  // A frame's first pass runs every pixel; a resuming pass only the rays the last pass left
  // unfinished, from its list (one invocation each, dispatched 1D): finished rays keep their
  // colour in out_color, and a pass that resumes a few rays costs a few rays.
  uvec2 pix = gl_GlobalInvocationID.xy;
  if ((fflags & FRAME_FRESH) != 0u && gl_WorkGroupSize.x == RAY_TILE && gl_WorkGroupSize.y == RAY_TILE) {
    // A first pass runs one workgroup per tile of its list (1D): those whose rays may meet
    // something, or (FRAME_EMPTY) the others. Each run of 8 invocations (a SIMD row on CPU
    // drivers, a quarter warp on GPUs) takes a 4x2 block of pixels instead of a row of 8:
    // closer rays, fewer iterations where lanes wait.
    uint t = tile_list[pc.tile_base + gl_WorkGroupID.x];
    uvec2 tile = uvec2(t & 0xFFFFu, t >> 16u);
    uint li = gl_LocalInvocationIndex, sg = li >> 3u, ln = li & 7u;
    pix = tile * RAY_TILE + uvec2((sg & 1u) * 4u + (ln & 3u), (sg >> 1u) * 2u + (ln >> 2u));
  }
  bool live = pix.x < W && pix.y < H;
  if ((fflags & FRAME_FRESH) == 0u) {
    uint i = (pc.tile_base + gl_WorkGroupID.x) * (gl_WorkGroupSize.x * gl_WorkGroupSize.y) + gl_LocalInvocationIndex;
    live = i < fr.list.x;
    uint packed = live ? ray_list[fr.list.y + i] : 0u;
    pix = uvec2(packed & 0xFFFFu, packed >> 16u);
  }
  uint taken = 0u;
  uint done = 0u;
  uint drops = 0u;
  uint unfinished = 0u;
  if (live) {
    uint idx = pix.y * W + pix.x;
    RayState st;
    if ((fflags & FRAME_FRESH) != 0u) {
      st.color = vec4(0.0); st.k = 0u; st.flags = 0u; st.depth = 0.0; st.lod_sum = 0.0; st.samples = 0u;
      st.t_end = 0.0; st.pad1 = 0u; st.pad2 = 0u;
      // MIP, MinIP: acc.r holds the extreme, past the end of [0, 1] until the first sample.
      if (mode == MODE_MIP) st.color.r = -1.0;
      if (mode == MODE_MINIP) st.color.r = 2.0;
    } else {
      st = load_ray(idx);
    }
    uint flags = st.flags;
    vec4 acc = st.color;
    float depth = st.depth;
    float lod_sum = st.lod_sum;
    uint nsamp = st.samples;
    const int nl = int(LEVELS);
    bool missed = false;
    RayState resume = st;
    float jit = (fflags & FRAME_JITTER) != 0u ? pixel_jitter(pix.x + W * pix.y) : 0.5;
    // Mode iso: the previous sample of this brick (re-read after a leap or on entering a brick,
    // so that a crossing next to a leapt cell is found), as a texel value at t_prev.
    bool prev_ok = false;
    float v_prev = 0.0, t_prev = 0.0;
    // The iso value in texel units and its normalised value.
    float iso_t = md.iso.x;
    float s_iso = clamp(iso_t * fr.value_map.x + fr.value_map.y, 0.0, 1.0);

    {
      float x = 2.0 * (float(pix.x) + 0.5) / float(W) - 1.0;
      float y = 1.0 - 2.0 * (float(pix.y) + 0.5) / float(H);
      vec3 o, d;
      if ((fflags & FRAME_ORTHO) != 0u) {
        float hh = 0.5 * fr.up.w;
        o = fr.eye.xyz + (x * fr.right.w * hh) * fr.right.xyz + (y * hh) * fr.up.xyz;
        d = fr.fwd.xyz;
      } else {
        float th = fr.fwd.w;
        o = fr.eye.xyz;
        d = normalize(fr.fwd.xyz + (x * fr.right.w * th) * fr.right.xyz + (y * th) * fr.up.xyz);
      }
      vec3 hs = fr.half_size.xyz;
      vec3 ou = (o + hs) / (2.0 * hs);
      vec3 du = d / (2.0 * hs);
      if (mode == MODE_SLICE) {
        slice_sample(ou, acc, flags, nsamp, lod_sum, missed, drops);
      } else {  // the march (not re-indented)
      vec3 inv = 1.0 / mix(du, vec3(1e-30), lessThan(abs(du), vec3(1e-30)));
      vec3 ta = -ou * inv, tb = (1.0 - ou) * inv;
      vec3 tn = min(ta, tb), tx = max(ta, tb);
      float t0 = max(max(tn.x, max(tn.y, tn.z)), 0.0);
      float t1 = min(tx.x, min(tx.y, tx.z));
      float Delta = fr.params.x * fr.half_size.w;
      float ert = fr.params.y;
      const uint b = BRICK;
      uint mark = fr.image.w;
      uint k = st.k;
      if ((fflags & FRAME_FRESH) != 0u) {
        // Outside its tile's range a ray meets only empty bricks and cells (the host projected
        // everything else, render/ray_bounds.h): it starts at the first sample past the range's
        // start and ends at its end, as if it had leapt there.
        vec2 tr = (fflags & FRAME_EMPTY) != 0u ? vec2(3.0e38, -3.0e38) : tile_range[(pix.y / RAY_TILE) * fr.list.w + pix.x / RAY_TILE];
        float lo = max(tr.x, t0), hi = min(tr.y, t1);
        bool any = t0 + jit * Delta < t1;
        if (lo < hi) {
          k = uint(max(ceil((lo - t0) / Delta - jit), 0.0));
          if (any && (k > 0u || hi < t1)) flags |= RAY_LEAPT;
          t1 = hi;
        } else {
          if (any) flags |= RAY_LEAPT;
          t1 = t0;
        }
        resume.t_end = t1;
      } else {
        t1 = min(t1, st.t_end);  // a resumed ray keeps its first pass's end
      }
      uint last_key = 0u;
      // Once a probe sequence of the shared half failed, the table is (nearly) full: this ray
      // stops probing it (its requests count as dropped), which keeps a flooded table cheap.
      bool table_full = false;
      uint last_up[4] = uint[4](0u, 0u, 0u, 0u);  // greedy: last key reported per level above
      bool shading = (fflags & FRAME_SHADING) != 0u;

      // lavapipe-style SIMD drivers run every statement of a loop body for the whole subgroup,
      // masked, whatever the branches: the missing-brick code (reports, the search for a
      // coarser resident level) therefore sits outside the brick loop. A lane that meets a
      // missing brick leaves the brick loop (`pend`); the subgroup handles all such lanes here,
      // once per round, and they resume in the brick loop on the coarser brick (`forced`). A
      // warm frame, where nothing is missing, runs this block once per ray instead of once per
      // brick crossing (docs/bench/render.md).
      bool pend = false, forced = false;
      // Mode iso: where the crossing was found (its brick's slot and the point in it); shaded
      // after the march, so that the loop body does not carry the gradient (CPU drivers run a
      // loop body's every statement for the whole subgroup).
      bool hit = false;
      uint hit_slot = 0u;
      vec3 hit_base = vec3(0.0), hit_local = vec3(0.0), hit_n = vec3(1.0);
      int fLs = 0;
      ivec3 fbks = ivec3(0);
      uint fws = 0u;
      float ftend = 0.0;
      // The march, compiled out of the variant for tiles whose rays meet nothing (FRAME_EMPTY).
      if ((fflags & FRAME_EMPTY) == 0u) {
      do {
        if (pend) {
          pend = false;
          float tk = t0 + (float(k) + jit) * Delta;
          vec3 u = ou + tk * du;
          int L = level_at(tk);
          ivec3 bk = brick_at(L, u);
          uint pi = page_index(L, bk);
          float texit = min(brick_exit(L, bk, ou, du), level_until(L));
          // Requests: the wanted brick (to the first-miss half on the ray's first miss, else to
          // the shared half unless it was the last one asked), then under greedy each missing
          // coarser brick on the way to the finest resident one. One call site: on lavapipe
          // the whole block runs for every subgroup, so its size is what it costs.
          bool rwant = !missed || pi + 1u != last_key;
          bool rfirst = !missed;
          uint rkey = pi + 1u;
          last_key = pi + 1u;
          if (!missed) {
            missed = true;
            resume.color = acc; resume.k = k; resume.flags = flags;
            resume.depth = depth; resume.lod_sum = lod_sum; resume.samples = nsamp;
          }
          // The finest coarser level that is on the GPU (the coarsest always is).
          int Ls;
          ivec3 bks = bk;
          uint ws = 0u;
          for (Ls = L + 1;; ++Ls) {
            if (rwant) {
              if (!rfirst && table_full) drops += 1u;
              else if (!report_missing(rkey, rfirst ? fr.misc.z : 0u)) {
                drops += 1u;
                if (!rfirst) table_full = true;
              }
            }
            rwant = false;
            if (Ls >= nl) break;
            bks = brick_at(Ls, u);
            uint pis = page_index(Ls, bks);
            ws = page[pis];
            if ((ws & PT_FLAG_MASK) != PT_MISSING) break;
            if ((fflags & FRAME_GREEDY) != 0u) {
              int up = Ls - L - 1;
              if (up >= 4 || last_up[up] != pis + 1u) {
                if (up < 4) last_up[up] = pis + 1u;
                rwant = true;
                rfirst = false;
                rkey = pis + 1u;
              }
            }
          }
          uint wsf = ws & PT_FLAG_MASK;
          if ((fflags & FRAME_FINAL_ONLY) != 0u && table_full) {
            t1 = t0;  // nothing left for this pass to ask for (gridleap_shared.h)
          } else if (Ls >= nl || wsf == PT_EMPTY_TREE) {
            k = sample_past(k, texit, t0, Delta, jit);
          } else {
            float tend = min(texit, brick_exit(Ls, bks, ou, du));
            if (wsf == PT_EMPTY) {
              k = sample_past(k, tend, t0, Delta, jit);
            } else {
              forced = true;
              fLs = Ls; fbks = bks; fws = ws; ftend = tend;
            }
          }
        }
      while (t1 > t0) {
        // Empty bricks are leapt in a loop of their own: a brick-loop iteration that only leaps
        // would otherwise run the sample loop's body once, masked (lavapipe runs a loop body for
        // the whole subgroup).
        int L;
        ivec3 bk;
        uint pi, w, wf;
        float texit;
        bool end = false;
        for (;;) {
          L = settle_sample(k, t0, Delta, jit);
          float tk = t0 + (float(k) + jit) * Delta;
          if (tk >= t1 || acc.a >= ert || extreme_at_end(acc, mode)) {
            end = true;
            break;
          }
          vec3 u = ou + tk * du;
          bk = brick_at(L, u);
          pi = page_index(L, bk);
          // MIP, MinIP (which cross many bricks a ray): a gather, not a storage-buffer load.
          w = mode == MODE_MIP || mode == MODE_MINIP ? imageLoad(page_tex, int(pi)).x : page[pi];
          texit = min(brick_exit(L, bk, ou, du), level_until(L));
          wf = w & PT_FLAG_MASK;
          if (forced || (wf != PT_EMPTY && wf != PT_EMPTY_TREE)) {
            // MIP, MinIP: a resident brick whose extreme cannot move the ray's is leapt whole.
            if (mode != MODE_MIP && mode != MODE_MINIP || forced || wf != PT_RESIDENT) break;
            uint sw = cell_bits[(w & PT_SLOT_MASK) * SLOT_WORDS + CELL_WORDS];
            if (mode == MODE_MIP ? float(sw >> 16u) * (1.0 / 65535.0) > acc.r : float(sw & 0xFFFFu) * (1.0 / 65535.0) < acc.r) break;
          }
          flags |= RAY_LEAPT;
          k = sample_past(k, texit, t0, Delta, jit);
        }
        if (end) break;
        int Ls = L;
        ivec3 bks = bk;
        uint ws = w;
        float tend = texit;
        if (forced) {
          // The coarser brick the missing-brick block chose for this very sample.
          forced = false;
          Ls = fLs; bks = fbks; ws = fws; tend = ftend;
        } else if (wf == PT_MISSING) {
          pend = true;
          break;
        }
        uint slot = ws & PT_SLOT_MASK;
        // Marks tell the pager what this pass used; odd marks (used after the ray first lacked
        // data) are bricks the next pass will need again.
        uint m2 = mark + (missed ? 1u : 0u);
        if (slot_use[slot] < m2) atomicMax(slot_use[slot], m2);

        vec3 slot_base = slot_origin(slot);
        vec3 n = vec3(fr.levels[Ls].dims.xyz);
        vec3 bo = vec3(bks) * float(b);
        uint es = level_stride_log2(Ls);
        uint m = 1u << es;
        float fb = float(b);
        const uint cb = BRICK / CELL;
        uint cell_base = slot * SLOT_WORDS;
        // MIP, MinIP: the span of the brick's cell extremes (gridleap_shared.h).
        vec2 span = vec2(0.0);
        if (mode == MODE_MIP || mode == MODE_MINIP) {
          uint sw = cell_bits[cell_base + CELL_WORDS];
          span = vec2(float(sw & 0xFFFFu), float(sw >> 16u)) * (1.0 / 65535.0);
        }
        bvec3 dpos = greaterThan(du, vec3(0.0));
        // MIP, MinIP: a leap is one cell, and where it lands is linear in the cell's index: in
        // units of samples, cell ci's far face along an axis lies at lk_a + ci * lk_b (the brick's
        // edge cells open: lk_edge), the brick's end at lk_end. One multiply-add a leap instead of
        // the cube's divisions, on the chain from one sample index to the next. Landing a hundredth
        // of a step early covers the rounding: a landing at most one sample early takes a sample of
        // the leapt cell (which cannot move the extreme), never skips one past it.
        vec3 lk_a = vec3(3.0e38), lk_b = vec3(0.0);
        uvec3 lk_edge = uvec3(0u);
        float lk_end = 0.0;
        if (mode == MODE_MIP || mode == MODE_MINIP) {
          bvec3 flat_ = lessThan(abs(du), vec3(1e-30));
          vec3 sd = 1.0 / (du * Delta);
          lk_b = mix(float(CELL) / n * sd, vec3(0.0), flat_);
          lk_a = mix(((bo + 0.5) / n - ou) * sd - (t0 / Delta + jit) + vec3(dpos) * lk_b, vec3(3.0e38), flat_);
          lk_edge = mix(uvec3(0u), uvec3(cb - 1u), dpos);
          lk_end = (min(tend, t1) - t0) / Delta - jit;
        }
        uint cached_cw = 0xFFFFFFFFu, cached_bits = 0u;
        // MIP, MinIP: sample k's position in the brick (voxel centres at integers), linear in k,
        // clamped to the volume's voxels and the brick's half-voxel margin: one multiply-add an
        // axis (DVR, whose loop holds more, was no faster so).
        vec3 l_a = (ou + (t0 + jit * Delta) * du) * n - 0.5 - bo, l_b = (Delta * du) * n;
        vec3 l_lo = max(vec3(-0.5), -bo), l_hi = min(vec3(fb - 0.5), n - 1.0 - bo);
        uint nsamp_brick = nsamp;
        prev_ok = false;
        // The first sample belongs to this brick by construction; later ones while inside.
        do {
          float t = t0 + (float(k) + jit) * Delta;
          vec3 uu = ou + t * du;
          vec3 local;
          if (mode == MODE_MIP || mode == MODE_MINIP) {
            local = clamp(l_a + float(k) * l_b, l_lo, l_hi);
          } else {
            vec3 c = clamp(uu * n - 0.5, vec3(0.0), n - 1.0);
            local = clamp(c - bo, vec3(-0.5), vec3(fb - 0.5));
          }
          // A cell the TF makes empty (its range covers every voxel a sample inside it
          // interpolates, with one voxel to spare) is leapt over like an empty brick: the next
          // sample is the first one past the cell's far face. Edge cells reach to the brick's
          // faces (tend), which bound the leap.
          // local lies in [-0.5, b - 0.5]: truncation toward zero gives cells 0 to b / CELL - 1.
          uvec3 ci = uvec3(ivec3(local * (1.0 / float(CELL))));
          uint cidx = ci.x + cb * (ci.y + cb * ci.z);
          // The word of 8 cells last read stays in a register: a storage-buffer load is a loop
          // over the lanes on CPU drivers, which skips the lanes that do not need it.
          const uint per_word = 32u / CELL_BITS;
          uint cw = cell_base + cidx / per_word;
          if (mode == MODE_MIP || mode == MODE_MINIP) {
            // MIP, MinIP: a gather each iteration (their rays change word every few samples).
            cached_bits = imageLoad(cell_tex, int(cw)).x;
          } else if (cw != cached_cw) {
            cached_bits = cell_bits[cw];
            cached_cw = cw;
          }
          uint r = (cached_bits >> ((cidx % per_word) * CELL_BITS)) & CELL_RADIUS_MAX;
          if (mode == MODE_MIP || mode == MODE_MINIP) {
            // The cell's quantised extreme: leapt (alone) when it cannot move the ray's, or
            // when the TF makes it invisible (the end value: MIP 0, MinIP CELL_RADIUS_MAX).
            // Steps on a square (gridleap_shared.h): finest near hi (MIP) or lo (MinIP), where the
            // extremes that rays have when they meet the cell mostly lie.
            float x = mode == MODE_MIP ? float(CELL_RADIUS_MAX - r) * (1.0 / float(CELL_RADIUS_MAX - 1u))
                                       : float(r) * (1.0 / float(CELL_RADIUS_MAX - 1u));
            float q = mode == MODE_MIP ? span.y - (span.y - span.x) * (x * x) : span.x + (span.y - span.x) * (x * x);
            bool still = r == (mode == MODE_MIP ? 0u : CELL_RADIUS_MAX) ||
                         (mode == MODE_MIP ? q <= acc.r : q >= acc.r);
            r = still ? 1u : 0u;
          }
          if (r != 0u && (mode == MODE_MIP || mode == MODE_MINIP)) {
            vec3 xf = mix(lk_a + vec3(ci) * lk_b, vec3(3.0e38), equal(ci, lk_edge));
            float xc = min(min(xf.x, min(xf.y, xf.z)), lk_end);
            k = align_up(max(k + 1u, uint(max(ceil(xc - 0.01), 0.0))), es);
            flags |= RAY_LEAPT;
            continue;
          }
          if (r != 0u) {
            // The cube of cells within r - 1 of this one is empty: the next sample is the first
            // one past its far face. Faces at the brick's edge are open (tend bounds the leap).
            ivec3 cl = max(ivec3(ci) - int(r - 1u), ivec3(0));
            ivec3 ch = min(ivec3(ci) + int(r), ivec3(int(cb)));
            vec3 lo = (bo + vec3(cl) * float(CELL) + 0.5) / n;
            vec3 hi = (bo + vec3(ch) * float(CELL) + 0.5) / n;
            vec3 tc = (mix(lo, hi, dpos) - ou) / du;
            bvec3 open_face = bvec3(dpos.x ? ch.x == int(cb) : cl.x == 0, dpos.y ? ch.y == int(cb) : cl.y == 0,
                                    dpos.z ? ch.z == int(cb) : cl.z == 0);
            tc = mix(tc, vec3(3.0e38), bvec3(uvec3(open_face) | uvec3(lessThan(abs(du), vec3(1e-30)))));
            float tcell = min(min(tc.x, min(tc.y, tc.z)), min(tend, t1));
            k = align_up(sample_past(k, tcell, t0, Delta, jit), es);
            flags |= RAY_LEAPT;
            prev_ok = false;
            continue;
          }
          if ((fflags & FRAME_CUT) != 0u && !kept(uu)) {
            // A cut-away sample adds nothing and does not stop the ray (section 9).
            k += m;
            prev_ok = false;
            continue;
          }
          float texel, s;
          if (mode == MODE_MIP || mode == MODE_MINIP) {
            // In the records' units, the unit folded into the value map.
            texel = sample_brick_raw(slot, slot_base, local + float(GHOST));
            s = clamp(texel * (fr.value_map.x * RAW_UNIT) + fr.value_map.y, 0.0, 1.0);
          } else {
            texel = texel_at(slot_base, local);
            s = clamp(texel * fr.value_map.x + fr.value_map.y, 0.0, 1.0);
          }
          nsamp += 1u;
          if (mode != MODE_DVR) {
            // Modes other than DVR: the mean level of the samples (MIP, MinIP: summed a brick at once).
            if (mode != MODE_MIP && mode != MODE_MINIP) lod_sum += float(Ls);
            if (mode == MODE_MIP || mode == MODE_MINIP) {
              // acc.r: the extreme so far (main turns it into colour; RAY_SAMPLED after the march).
              acc.r = mode == MODE_MIP ? max(acc.r, s) : min(acc.r, s);
              k += m;
              continue;
            }
            // Mode iso (section 8): the first crossing between two consecutive kept samples.
            if (!prev_ok && k >= m) {
              float tp = t0 + (float(k - m) + jit) * Delta;
              vec3 up_ = ou + tp * du;
              if ((fflags & FRAME_CUT) == 0u || kept(up_)) {
                vec3 cp = clamp(up_ * n - 0.5, vec3(0.0), n - 1.0);
                v_prev = texel_at(slot_base, clamp(cp - bo, vec3(-2.0), vec3(fb + 1.0)));
                t_prev = tp;
                prev_ok = true;
              }
            }
            if (prev_ok && (v_prev - iso_t) * (texel - iso_t) <= 0.0 && v_prev != texel) {
              float ts = t_prev + (t - t_prev) * (iso_t - v_prev) / (texel - v_prev);
              vec3 cs = clamp((ou + ts * du) * n - 0.5, vec3(0.0), n - 1.0);
              hit = true;
              hit_slot = slot;
              hit_base = slot_base;
              hit_local = clamp(cs - bo, vec3(-1.0), vec3(fb));
              hit_n = n;
              acc = vec4(0.0, 0.0, 0.0, 1.0);
              depth = ts;
              flags |= RAY_HAS_DEPTH | RAY_SAMPLED;
              k += m;
              break;
            }
            prev_ok = true;
            v_prev = texel;
            t_prev = t;
            k += m;
            continue;
          }
          vec4 c4 = tf_lookup(s);
          if (c4.a > 0.0) {
            flags |= RAY_SAMPLED;
            // The table holds opacity already corrected for Delta (model section 3); coarse
            // levels step 2^e times further: (1 - a)^(2^e) by squaring, in a loop whose trip count
            // is the same for every lane (a pow costs every lane its log and exp). e <= L.
            float keep = 1.0 - min(c4.a, 1.0);
            for (int q = 0; q < nl - 1; ++q)
              if (q < int(es)) keep *= keep;
            float alpha = 1.0 - keep;
            vec3 rgb = c4.rgb;
            if (shading) {
              vec3 g;
              g.x = texel_at(slot_base, local + vec3(1, 0, 0)) - texel_at(slot_base, local - vec3(1, 0, 0));
              g.y = texel_at(slot_base, local + vec3(0, 1, 0)) - texel_at(slot_base, local - vec3(0, 1, 0));
              g.z = texel_at(slot_base, local + vec3(0, 0, 1)) - texel_at(slot_base, local - vec3(0, 0, 1));
              g *= 0.5;
              if (length(g) >= fr.value_map.z) {
                vec3 gw = g * n / (2.0 * hs);
                float nl_ = abs(dot(gw, d)) / length(gw);
                rgb = rgb * (0.3 + 0.7 * nl_) + 0.2 * pow(nl_, 20.0);
              }
            }
            // Each sample's level weighted by what it adds to A: the lod layer's mean is the
            // level of what the pixel shows (a faint sample at the TF's threshold hardly counts).
            lod_sum += (1.0 - acc.a) * alpha * float(Ls);
            acc.rgb += (1.0 - acc.a) * alpha * rgb;
            acc.a += (1.0 - acc.a) * alpha;
            if ((flags & RAY_HAS_DEPTH) == 0u && acc.a >= 0.5) {
              depth = t;
              flags |= RAY_HAS_DEPTH;
            }
          }
          k += m;
          if (acc.a >= ert) break;
        } while (mode == MODE_MIP || mode == MODE_MINIP ? float(k) < lk_end : t0 + (float(k) + jit) * Delta < min(tend, t1));
        if (mode == MODE_MIP || mode == MODE_MINIP) lod_sum += float(Ls) * float(nsamp - nsamp_brick);
      }
      } while (pend);
      }
      if (mode == MODE_ISO && hit) {
        // Section 8: rgb(s_iso) shaded with the gradient at the crossing, on the level of sample k.
        vec3 gp = hit_local + float(GHOST);
        vec3 g;
        g.x = sample_brick(hit_slot, hit_base, gp + vec3(1, 0, 0)) - sample_brick(hit_slot, hit_base, gp - vec3(1, 0, 0));
        g.y = sample_brick(hit_slot, hit_base, gp + vec3(0, 1, 0)) - sample_brick(hit_slot, hit_base, gp - vec3(0, 1, 0));
        g.z = sample_brick(hit_slot, hit_base, gp + vec3(0, 0, 1)) - sample_brick(hit_slot, hit_base, gp - vec3(0, 0, 1));
        g *= 0.5;
        vec3 rgb = tf_lookup(s_iso).rgb;
        if (length(g) >= fr.value_map.z) {
          vec3 gw = g * hit_n / (2.0 * hs);
          float nl_ = abs(dot(gw, d)) / length(gw);
          rgb = rgb * (0.3 + 0.7 * nl_) + 0.2 * pow(nl_, 20.0);
        }
        acc = vec4(rgb, 1.0);
      }
      }  // the march
      if (extreme_at_end(acc, mode)) acc.a = 1.0;  // ended by the TF: its class is saturated
      if ((mode == MODE_MIP || mode == MODE_MINIP) && has_extreme(acc, mode)) flags |= RAY_SAMPLED;
      if (acc.a >= fr.params.y) flags |= RAY_SATURATED;
      taken = nsamp - st.samples;
    }

    // As the reference renderer: saturated, else met non-zero opacity, else crossed the box
    // through nothing visible (leapt or sampled zero opacity), else took no sample.
    uint cls = (flags & RAY_SATURATED) != 0u ? CLASS_SATURATED
             : (flags & RAY_SAMPLED) != 0u ? CLASS_DENSE
             : ((flags & RAY_LEAPT) != 0u || nsamp > 0u) ? CLASS_EMPTY : CLASS_NONE;
    // DVR: the mean level of the samples weighted by what each added to A (the level of what the
    // pixel shows); the other modes: the mean level of the samples taken.
    bool shows = mode == MODE_DVR ? acc.a > 0.0 : nsamp > 0u;
    float mean_lod = !shows ? 0.0 : mode == MODE_DVR ? lod_sum / acc.a : lod_sum / float(nsamp);
    vec4 outc = acc;
    if (mode == MODE_MIP || mode == MODE_MINIP) {
      // Section 8: the TF at the extreme, its opacity uncorrected (the table is baked so).
      vec4 c4 = tf_lookup(acc.r);
      outc = has_extreme(acc, mode) ? vec4(c4.a * c4.rgb, c4.a) : vec4(0.0);
    }
    if ((fflags & FRAME_DEBUG_CLASS) != 0u) {
      outc = cls == CLASS_EMPTY ? vec4(0, 1, 0, 1) : cls == CLASS_SATURATED ? vec4(0, 0, 1, 1)
           : cls == CLASS_DENSE ? vec4(1, 0, 0, 1) : vec4(0);
    } else if ((fflags & FRAME_DEBUG_LOD) != 0u) {
      // Level 0 white (as the reference renderer paints it), through yellow to red at the
      // coarsest level.
      float f = nl > 1 ? mean_lod / float(nl - 1) : 0.0;
      outc = shows ? vec4(1.0, clamp(1.0 - f, 0.0, 1.0), clamp(1.0 - 2.0 * f, 0.0, 1.0), 1.0) : vec4(0);
    }
    out_color[idx] = outc;
    if ((FRAME_FLAGS & FRAME_NO_LAYERS) == 0u)
      out_layers[idx] = vec4((flags & RAY_HAS_DEPTH) != 0u ? depth : uintBitsToFloat(0x7F800000u),
                             mean_lod, float(cls), 0.0);
    // Only a ray that lacked data runs again (the next pass runs the listed ones; a frame's
    // first pass reads no state): its state is written as three 16-byte stores (one lane loop
    // each on CPU drivers, against one per member for a struct store), a finished ray's not at all.
    if (missed) store_ray(idx, resume);
    done = missed ? 0u : 1u;
    unfinished = missed ? 1u : 0u;
  }
  // One atomic per subgroup and counter: all lanes hitting one address would serialise.
  uint sum_taken = subgroupAdd(taken);
  uint sum_done = subgroupAdd(done);
  uint sum_drops = subgroupAdd(drops);
  uint sum_unfinished = subgroupAdd(unfinished);
  uint list_at = subgroupExclusiveAdd(unfinished);
  uint list_base = 0u;
  if (subgroupElect()) {
    if (sum_taken > 0u) atomicAdd(counters.samples, sum_taken);
    if (sum_done > 0u) atomicAdd(counters.finished, sum_done);
    if (sum_drops > 0u) atomicAdd(counters.dropped, sum_drops);
    if (sum_unfinished > 0u) list_base = atomicAdd(counters.unfinished, sum_unfinished);
  }
  list_base = subgroupBroadcastFirst(list_base);
  if (unfinished != 0u) ray_list[fr.list.z + list_base + list_at] = pix.x | (pix.y << 16u);
}
