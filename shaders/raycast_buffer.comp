#version 460
// The ray-guided raycast of one pass, reading the brick pool from a texel buffer (design reference Algorithm 1, rendering model sections
// 4 and 5): one invocation per pixel, resuming where its ray first lacked data last pass.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_ballot : require
#include "gridleap_shared.h"

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z = 1) in;
// The source's level count and the render brick edge, fixed per renderer (VulkanRenderer::
// pipeline_key): constant trip counts and strides let the compiler unroll and fold.
layout(constant_id = 4) const uint LEVELS = 1u;
layout(constant_id = 5) const uint BRICK = 32u;
// The frame's FRAME_* flags, fixed per pipeline (VulkanRenderer::pipeline_key) so that the
// compiler removes what the frame does not use.
layout(constant_id = 3) const uint FRAME_FLAGS = 0u;

layout(std140, binding = BIND_FRAME) uniform FrameBlock { FrameUniforms fr; ModeUniforms md; };
layout(std430, binding = BIND_PAGES) readonly buffer Pages { uint page[]; };
layout(std430, binding = BIND_HASH) coherent buffer Hash { uint hash_table[]; };
layout(std430, binding = BIND_RAYS) buffer Rays { uvec4 rays4[]; };  // RayState[], 3 words of 16 bytes each
layout(std430, binding = BIND_COLOR) writeonly buffer ColorOut { vec4 out_color[]; };
layout(std430, binding = BIND_LAYERS) writeonly buffer LayersOut { vec4 out_layers[]; };
layout(std140, binding = BIND_TF) uniform TfBlock { uvec4 tf[TF_ENTRIES]; };
// The pool as slots of S^3 records, x fastest: record v holds the 2x2 corners (dx fastest, then
// dy) of voxel v in its z slice (host: expand_corners), so a trilinear sample is two loads, at
// v and v + S^2. A record is one texel: R32 (uint8 values), RG32 (uint16), RGBA32 (float), one
// declaration each, of which VOXEL_BYTES keeps one. A storage texel buffer: lavapipe loads its
// texels in straight-line code, where a uniform texel buffer's texelFetch is a call, and CPU
// drivers allow 4x the bytes of a storage buffer.
layout(binding = BIND_POOL_BUFFER, r32ui) uniform readonly restrict uimageBuffer pool_r32;
layout(binding = BIND_POOL_BUFFER, rg32ui) uniform readonly restrict uimageBuffer pool_rg32;
layout(binding = BIND_POOL_BUFFER, rgba32ui) uniform readonly restrict uimageBuffer pool_rgba32;
// Bytes per voxel value: 1 (uint8), 2 (uint16, int16 shifted), 4 (float32).
layout(constant_id = 2) const uint VOXEL_BYTES = 1u;
layout(std430, binding = BIND_SLOT_USE) coherent buffer SlotUse { uint slot_use[]; };
layout(std430, binding = BIND_COUNTERS) coherent buffer CountersBlock { Counters counters; };
layout(std430, binding = BIND_CELLS) readonly buffer Cells { uint cell_bits[]; };
layout(binding = BIND_CELLS_TEX, r32ui) uniform readonly restrict uimageBuffer cell_tex;  // the same words, for gathers
layout(binding = BIND_PAGES_TEX, r32ui) uniform readonly restrict uimageBuffer page_tex;  // page[], for gathers
layout(std430, binding = BIND_RAY_LIST) buffer RayList { uint ray_list[]; };
layout(std430, binding = BIND_TILE_RANGE) readonly buffer TileRange { vec2 tile_range[]; };
layout(std430, binding = BIND_TILE_LIST) readonly buffer TileList { uint tile_list[]; };
layout(push_constant) uniform PushBlock { RaycastPush pc; };

vec4 bytes4(uint w) { return vec4(uvec4(w, w >> 8u, w >> 16u, w >> 24u) & 0xFFu) * (1.0 / 255.0); }
vec4 halves4(uvec2 w) { return vec4(uvec4(w.x, w.x >> 16u, w.y, w.y >> 16u) & 0xFFFFu) * (1.0 / 65535.0); }

// Trilinear by hand from one record. On CPU drivers (lavapipe) this is several times faster
// than their software texture filtering.
float sample_brick(uint slot, vec3 slot_base, vec3 p) {
  const uint S = BRICK + 2u * GHOST;
  vec3 i0f = clamp(floor(p), vec3(0.0), vec3(float(S - 2u)));
  vec3 f = p - i0f;
  uvec3 i0 = uvec3(i0f);
  uint v = slot * S * S * S + i0.x + S * (i0.y + S * i0.z);
  vec4 z0, z1;  // (c000, c100, c010, c110) and the same at z + 1
  const uint sz = S * S;
  if (VOXEL_BYTES == 1u) {
    z0 = bytes4(imageLoad(pool_r32, int(v)).x); z1 = bytes4(imageLoad(pool_r32, int(v + sz)).x);
  } else if (VOXEL_BYTES == 2u) {
    z0 = halves4(imageLoad(pool_rg32, int(v)).xy); z1 = halves4(imageLoad(pool_rg32, int(v + sz)).xy);
  } else {
    z0 = uintBitsToFloat(imageLoad(pool_rgba32, int(v))); z1 = uintBitsToFloat(imageLoad(pool_rgba32, int(v + sz)));
  }
  vec4 c = mix(z0, z1, f.z);
  vec2 cy = mix(c.xy, c.zw, f.y);
  return mix(cy.x, cy.y, f.x);
}

// The trilinear value at p in the records' own units (uint8: 0-255, uint16: 0-65535, float as
// is; RAW_UNIT converts), for MIP and MinIP, which fold the unit into the value map. p lies
// within the brick's half-voxel margin plus GHOST, so its cell needs no clamp. It reads the
// records itself: with one function shared with sample_brick, lavapipe's MIP loop executed 55%
// more instructions (valgrind --tool=cachegrind, docs/status.md).
const float RAW_UNIT = VOXEL_BYTES == 1u ? 1.0 / 255.0 : VOXEL_BYTES == 2u ? 1.0 / 65535.0 : 1.0;
float sample_brick_raw(uint slot, vec3 slot_base, vec3 p) {
  const uint S = BRICK + 2u * GHOST;
  vec3 i0f = floor(p);
  vec3 f = fract(p);
  uvec3 i0 = uvec3(i0f);
  uint v = slot * S * S * S + i0.x + S * (i0.y + S * i0.z);
  vec4 z0, z1;
  const uint sz = S * S;
  if (VOXEL_BYTES == 1u) {
    uint w0 = imageLoad(pool_r32, int(v)).x, w1 = imageLoad(pool_r32, int(v + sz)).x;
    z0 = vec4(uvec4(w0, w0 >> 8u, w0 >> 16u, w0 >> 24u) & 0xFFu);
    z1 = vec4(uvec4(w1, w1 >> 8u, w1 >> 16u, w1 >> 24u) & 0xFFu);
  } else if (VOXEL_BYTES == 2u) {
    uvec2 w0 = imageLoad(pool_rg32, int(v)).xy, w1 = imageLoad(pool_rg32, int(v + sz)).xy;
    z0 = vec4(uvec4(w0.x, w0.x >> 16u, w0.y, w0.y >> 16u) & 0xFFFFu);
    z1 = vec4(uvec4(w1.x, w1.x >> 16u, w1.y, w1.y >> 16u) & 0xFFFFu);
  } else {
    z0 = uintBitsToFloat(imageLoad(pool_rgba32, int(v))); z1 = uintBitsToFloat(imageLoad(pool_rgba32, int(v + sz)));
  }
  vec4 c = mix(z0, z1, f.z);
  vec2 cy = mix(c.xy, c.zw, f.y);
  return mix(cy.x, cy.y, f.x);
}

#include "raycast_body.glsl"
