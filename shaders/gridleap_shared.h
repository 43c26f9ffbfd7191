// Written once, read by both the C++ host (server/render) and the GLSL compute shaders:
// struct layouts, descriptor bindings, page-table and ray-state encodings. The C++ side checks
// the layouts with static_asserts, so a field added on one side only fails the build.
#ifndef GRIDLEAP_SHARED_H
#define GRIDLEAP_SHARED_H

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
namespace gridleap::gpu {
using uint = uint32_t;
struct alignas(16) vec4 { float x, y, z, w; };
struct alignas(16) ivec4 { int32_t x, y, z, w; };
struct alignas(16) uvec4 { uint32_t x, y, z, w; };
#define GLP_CONST(type, name, value) inline constexpr type name = value
#else
#define GLP_CONST(type, name, value) const type name = value
#endif

// ---- descriptor bindings (set 0); macros because GLSL layout(binding=) wants a literal --------
#define BIND_FRAME 0      // uniform FrameUniforms
#define BIND_PAGES 1      // buffer uint page[]: one word per brick of every level
#define BIND_HASH 2       // buffer uint hash[2 * size]: missing-brick keys, 0 empty; 2nd half: first misses
#define BIND_RAYS 3       // buffer RayState rays[]: per-pixel resume state
#define BIND_COLOR 4      // buffer vec4 color[]: premultiplied (C, A) of this pass
#define BIND_LAYERS 5     // buffer vec4 layers[]: depth, mean level, class, 0
#define BIND_TF 6         // uniform uvec4 tf[TF_ENTRIES]: baked TF (x rgb, y alpha corrected for Delta; TF_RGB_BITS)
#define BIND_POOL 7       // sampler3D: the brick atlas
#define BIND_SLOT_USE 8   // buffer uint slot_use[]: last pass mark per pool slot
#define BIND_COUNTERS 9   // buffer Counters
#define BIND_POOL_BUFFER 10  // uimageBuffer: the brick pool as 2x2-corner records (CPU devices; the other mode)
#define BIND_CELLS 11     // buffer uint cells[]: per pool slot, CELL_BITS per CELL^3 cell: its empty radius (below)
#define BIND_RAY_LIST 12  // buffer uint ray_list[2 * W * H]: two halves, the rays a pass left unfinished (x | y << 16)
#define BIND_TILE_RANGE 13  // buffer vec2 tile_range[]: per RAY_TILE^2 pixel tile, where its rays may meet anything visible (render/ray_bounds.h)
#define BIND_TILE_LIST 14  // buffer uint tile_list[]: a first pass's tiles (x | y << 16), those with a range first
// uimageBuffer: the same words as BIND_CELLS (R32_UINT), which MIP and MinIP read with a gather
// in their sample loop (CPU drivers loop lane by lane over a storage-buffer load; an image load
// is a gather in straight-line code, where a uniform texel buffer's texelFetch is a call). The
// other modes read BIND_CELLS, whose lane loop skips the lanes that keep their cached word.
#define BIND_CELLS_TEX 15
#define BIND_PAGES_TEX 16  // uimageBuffer: the page table (BIND_PAGES) for MIP and MinIP's brick loop, likewise
#define BINDING_COUNT 17

// ---- page table words (paper section 3.3) ----------------------------------------------------
// The top two bits say what the brick is; a resident brick keeps its pool slot in the rest.
GLP_CONST(uint, PT_FLAG_MASK, 0xC0000000u);
GLP_CONST(uint, PT_MISSING, 0x00000000u);     // not on the GPU (or not classified yet)
GLP_CONST(uint, PT_EMPTY, 0x40000000u);       // transfer function gives zero opacity over it
GLP_CONST(uint, PT_EMPTY_TREE, 0x80000000u);  // empty, and so are all its finer descendants
GLP_CONST(uint, PT_RESIDENT, 0xC0000000u);    // in the pool; slot in PT_SLOT_MASK
GLP_CONST(uint, PT_SLOT_MASK, 0x3FFFFFFFu);
// Host-only detail of a missing word: its range is known and the TF makes it non-empty, so a
// request loads it without asking the source for a range first. The GPU sees only "missing".
GLP_CONST(uint, PT_MISSING_NONEMPTY, 0x00000001u);

// ---- ray state flags -------------------------------------------------------------------------
GLP_CONST(uint, RAY_HAS_DEPTH, 2u);    // depth holds where A first reached 0.5
GLP_CONST(uint, RAY_LEAPT, 4u);        // leapt over at least one empty brick
GLP_CONST(uint, RAY_SAMPLED, 8u);      // met non-zero opacity
GLP_CONST(uint, RAY_SATURATED, 16u);   // stopped by early ray termination

// Classification codes of the class layer (FrameRenderer::class_layer).
GLP_CONST(uint, CLASS_NONE, 0u);
GLP_CONST(uint, CLASS_EMPTY, 1u);
GLP_CONST(uint, CLASS_SATURATED, 2u);
GLP_CONST(uint, CLASS_DENSE, 3u);

// ---- frame flags -----------------------------------------------------------------------------
GLP_CONST(uint, FRAME_ORTHO, 1u);
GLP_CONST(uint, FRAME_SHADING, 2u);
GLP_CONST(uint, FRAME_FULL_RES, 4u);
GLP_CONST(uint, FRAME_GREEDY, 8u);
GLP_CONST(uint, FRAME_DEBUG_CLASS, 16u);
GLP_CONST(uint, FRAME_DEBUG_LOD, 32u);
GLP_CONST(uint, FRAME_FRESH, 64u);  // the frame's first pass: every ray starts at its entry, no state to read
// The dispatch of a first pass over the tiles whose rays meet nothing: the march is compiled out
// (CPU drivers run every loop body once per SIMD row, even with no lane in it).
GLP_CONST(uint, FRAME_EMPTY, 128u);
// The compositing mode (rendering model sections 8 and 11) in bits 8-10: (flags & FRAME_MODE_MASK)
// >> FRAME_MODE_SHIFT is one of MODE_*. A slice is a ray of one sample a pixel.
GLP_CONST(uint, FRAME_MODE_SHIFT, 8u);
GLP_CONST(uint, FRAME_MODE_MASK, 0x700u);
GLP_CONST(uint, MODE_DVR, 0u);
GLP_CONST(uint, MODE_MIP, 1u);
GLP_CONST(uint, MODE_MINIP, 2u);
GLP_CONST(uint, MODE_ISO, 3u);
GLP_CONST(uint, MODE_SLICE, 4u);
GLP_CONST(uint, FRAME_CUT, 0x800u);     // clip planes or a crop box (section 9): ModeUniforms
GLP_CONST(uint, FRAME_JITTER, 0x1000u); // samples shifted by the pixel's PCG hash (section 10)
// The frame writes no depth, level and class layers (a stream's): out_layers is a token buffer.
// A pipeline constant, not a uniform: lavapipe recompiles shaders per value of a uniform that
// decides a branch (its uniform inlining), which made every pass slower and grew the heap.
GLP_CONST(uint, FRAME_NO_LAYERS, 0x2000u);
// Only the converged frame is used (FrameParams::progressive off): a ray that lacked data and can
// no longer record requests (the table's shared half is full) stops there, since what it would
// add is a coarse colour nobody sees; the next pass resumes it at its first miss all the same.
GLP_CONST(uint, FRAME_FINAL_ONLY, 0x4000u);
GLP_CONST(uint, MAX_CLIP_PLANES, 6u);
// MIP and MinIP (not the other modes): a cell holds, instead of its empty radius, its largest
// (MIP) or smallest (MinIP) normalised value quantised conservatively to CELL_RADIUS_MAX steps,
// so that a ray leaps a cell that cannot change its extreme; the end value (MIP 0, MinIP
// CELL_RADIUS_MAX) marks a cell the TF makes invisible at and below its largest value (above its
// smallest), leapt by every ray. The others are steps of the brick's own span: after a slot's
// cell words, one word holds [lo, hi] (16-bit unorms of s, lo rounded down, hi up) over its
// visible cells' extremes; a MIP cell q in 1..15 is at most hi - (hi - lo)(1 - (q - 1)/14)^2, a
// MinIP cell q in 0..14 at least lo + (hi - lo)(q/14)^2: steps on a square, finest near hi (lo),
// where the extreme a ray has gathered when it meets the cell mostly lies (7% fewer MIP samples
// on the MNI rotation than even steps). A ray leaps the whole brick when hi (MIP) or lo (MinIP)
// cannot move its extreme.

GLP_CONST(uint, MAX_LEVELS, 24u);
GLP_CONST(uint, MAX_PROBES, 10u);   // hash-table probes before a request is dropped
GLP_CONST(uint, TF_ENTRIES, 4096u); // baked transfer-function table, read at the nearest entry
// A table entry is two words: x holds r, g, b as unorms of TF_RGB_BITS (r lowest), y the float
// bits of alpha. One two-word gather a sample: CPU drivers gather uniform loads word by word.
GLP_CONST(uint, TF_RGB_BITS, 10u);
GLP_CONST(uint, GHOST, 2u);         // ghost voxels per side of a render brick (trilinear + gradient)
// Edge of the cells inside a render brick that rays leap over when the TF makes them empty
// (finer than the paper's per-brick leaping; the brick edge must be a multiple of it).
GLP_CONST(uint, CELL, 4u);
// Each cell holds its empty radius r: 0 when the TF makes it visible, else the Chebyshev distance
// (in cells, at most CELL_RADIUS_MAX) to the nearest visible cell of its brick, so that the cube
// of cells within r - 1 of it is empty and a ray leaps the whole cube at once. Cells past the
// brick's faces count as empty: the leap stops at the brick's exit anyway.
GLP_CONST(uint, CELL_BITS, 4u);
GLP_CONST(uint, CELL_RADIUS_MAX, 15u);
// Pixels per edge of the tiles whose rays share one t range of tile_range (a frame's first pass
// starts each ray at its tile's start and ends it at its end).
GLP_CONST(uint, RAY_TILE, 8u);

// Per level: its layout and where the frame samples it (rendering model section 12, written by
// the host from render/level_choice.h, so that the shader picks the level the reference does).
struct LevelInfo {
  ivec4 dims;   // voxels per axis, w the stride exponent e: samples of this level lie at k = 0 mod 2^e
  ivec4 grid;   // bricks per axis, w = page-table offset of the level
  vec4 lod;     // x: the t from which the rule picks this level (0 for level 0; +inf never),
                // y: the t where it stops picking it (+inf for the last); zw unused
};

struct FrameUniforms {
  vec4 eye;        // xyz eye (perspective) or view centre (orthographic)
  vec4 fwd;        // xyz f, w tan(fov_y/2)
  vec4 right;      // xyz r, w aspect W/H
  vec4 up;         // xyz u, w orthographic view height
  vec4 half_size;  // xyz half of the world box, w reference step delta
  vec4 params;     // x step (finest voxels), y ert, zw unused
  vec4 value_map;  // x, y: s = texel*x + y; z: gradient threshold (in texel units); w unused
  vec4 pool_inv;   // xyz 1 / atlas texel dims, w unused
  ivec4 pool_slots;// slots per atlas axis, w slot edge (b + 2g)
  uvec4 image;     // x W, y H, z flags (FRAME_*, also the pipeline's FRAME_FLAGS), w pass mark (for slot_use)
  uvec4 misc;      // x level count, y brick edge b, z hash size, w cells per brick axis (b / CELL)
  uvec4 list;      // x rays the last pass left unfinished (a resuming pass runs just those), y offset of
                   // their list in ray_list, z offset of the list this pass writes, w tiles per row of tile_range
  LevelInfo levels[MAX_LEVELS];
};

// What the modes of rendering model sections 8-11 add to a frame (after the levels).
struct ModeUniforms {
  vec4 iso;        // x iso value in texel units (mode iso), yzw unused
  vec4 crop_lo;    // xyz u0 of the crop box (texture coordinates), w unused
  vec4 crop_hi;    // xyz u1
  vec4 clip[MAX_CLIP_PLANES];  // xyz normal, w offset (world); w = 3e38 where unused
};

struct ModeFrame {
  FrameUniforms fr;
  ModeUniforms md;
};

struct RayState {
  vec4 color;      // premultiplied (C, A) where the ray resumes
  uint k;          // index of the next sample: t_k = t0 + (k + 0.5) * Delta
  uint flags;      // RAY_*
  float depth;     // where A first reached 0.5 (valid with RAY_HAS_DEPTH)
  float lod_sum;   // sum of the samples' levels weighted by what each adds to A (mean: lod_sum / A)
  uint samples;    // samples taken so far
  float t_end;     // where the ray ends: its box exit, or earlier its tile's range end (first pass)
  uint pad1, pad2;
};

// Push constants of the raycast: where in tile_list a first pass's dispatch starts.
struct RaycastPush {
  uint tile_base;  // first workgroup of the dispatch in its list: tiles of a first pass, rays of a resuming one
};

struct Counters {
  uint samples;      // samples taken this pass (summed per subgroup)
  uint dropped;      // requests that found no free hash slot within MAX_PROBES
  uint unfinished;   // rays that lacked data somewhere (0: converged); also the length of the list written
  uint finished;     // rays whose colour is final after this pass
};

#ifdef __cplusplus
static_assert(sizeof(LevelInfo) == 48);
static_assert(offsetof(LevelInfo, lod) == 32);
static_assert(sizeof(FrameUniforms) == 12 * 16 + MAX_LEVELS * 48);
static_assert(offsetof(FrameUniforms, levels) == 12 * 16);
static_assert(offsetof(FrameUniforms, image) == 9 * 16);
static_assert(sizeof(ModeUniforms) == (3 + MAX_CLIP_PLANES) * 16);
static_assert(offsetof(ModeFrame, md) == sizeof(FrameUniforms));
static_assert(sizeof(RayState) == 48);
static_assert(offsetof(RayState, k) == 16 && offsetof(RayState, samples) == 32 && offsetof(RayState, t_end) == 36);
static_assert(sizeof(Counters) == 16);
static_assert(sizeof(RaycastPush) == 4);
}  // namespace gridleap::gpu
#endif
#undef GLP_CONST
#endif
