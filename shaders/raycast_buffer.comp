#version 460
// The ray-guided raycast of one pass, reading the brick pool from a storage buffer (design reference Algorithm 1, rendering model sections
// 4 and 5): one invocation per pixel, resuming where its ray first lacked data last pass.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "gridleap_shared.h"

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z = 1) in;

layout(std140, binding = BIND_FRAME) uniform FrameBlock { FrameUniforms fr; };
layout(std430, binding = BIND_PAGES) readonly buffer Pages { uint page[]; };
layout(std430, binding = BIND_HASH) coherent buffer Hash { uint hash_table[]; };
layout(std430, binding = BIND_RAYS) buffer Rays { RayState rays[]; };
layout(std430, binding = BIND_COLOR) writeonly buffer ColorOut { vec4 out_color[]; };
layout(std430, binding = BIND_LAYERS) writeonly buffer LayersOut { vec4 out_layers[]; };
layout(std140, binding = BIND_TF) uniform TfBlock { vec4 tf[TF_ENTRIES]; };
layout(std430, binding = BIND_POOL_BUFFER) readonly buffer PoolWords { uint pool_words[]; };
// Bytes per voxel in the pool: 1 (uint8), 2 (uint16, int16 shifted), 4 (float32).
layout(constant_id = 2) const uint VOXEL_BYTES = 1u;
layout(std430, binding = BIND_SLOT_USE) coherent buffer SlotUse { uint slot_use[]; };
layout(std430, binding = BIND_COUNTERS) coherent buffer CountersBlock { Counters counters; };
layout(std430, binding = BIND_CELLS) readonly buffer Cells { uint cell_bits[]; };

float pool_voxel(uint i) {
  if (VOXEL_BYTES == 1u) return float((pool_words[i >> 2u] >> ((i & 3u) * 8u)) & 0xFFu) * (1.0 / 255.0);
  if (VOXEL_BYTES == 2u) return float((pool_words[i >> 1u] >> ((i & 1u) * 16u)) & 0xFFFFu) * (1.0 / 65535.0);
  return uintBitsToFloat(pool_words[i]);
}

// The pool as slots of S^3 voxels in a buffer, x fastest; trilinear by hand. On CPU drivers
// (lavapipe) this is several times faster than their software texture filtering.
float sample_brick(uint slot, vec3 slot_base, vec3 p) {
  uint S = uint(fr.pool_slots.w);
  vec3 i0f = clamp(floor(p), vec3(0.0), vec3(float(S - 2u)));
  vec3 f = p - i0f;
  uvec3 i0 = uvec3(i0f);
  uint base = slot * S * S * S + i0.x + S * (i0.y + S * i0.z);
  uint sy = S, sz = S * S;
  float c000 = pool_voxel(base), c100 = pool_voxel(base + 1u);
  float c010 = pool_voxel(base + sy), c110 = pool_voxel(base + sy + 1u);
  float c001 = pool_voxel(base + sz), c101 = pool_voxel(base + sz + 1u);
  float c011 = pool_voxel(base + sz + sy), c111 = pool_voxel(base + sz + sy + 1u);
  float c00 = mix(c000, c100, f.x), c10 = mix(c010, c110, f.x);
  float c01 = mix(c001, c101, f.x), c11 = mix(c011, c111, f.x);
  return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}

#include "raycast_body.glsl"
