#version 460
// The ray-guided raycast of one pass, sampling the brick pool as a 3D image (design reference Algorithm 1, rendering model sections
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

layout(std140, binding = BIND_FRAME) uniform FrameBlock { FrameUniforms fr; ModeUniforms md; };
layout(std430, binding = BIND_PAGES) readonly buffer Pages { uint page[]; };
layout(std430, binding = BIND_HASH) coherent buffer Hash { uint hash_table[]; };
layout(std430, binding = BIND_RAYS) buffer Rays { uvec4 rays4[]; };  // RayState[], 3 words of 16 bytes each
layout(std430, binding = BIND_COLOR) writeonly buffer ColorOut { vec4 out_color[]; };
layout(std430, binding = BIND_LAYERS) writeonly buffer LayersOut { vec4 out_layers[]; };
layout(std140, binding = BIND_TF) uniform TfBlock { uvec4 tf[TF_ENTRIES]; };
layout(binding = BIND_POOL) uniform sampler3D pool;
layout(std430, binding = BIND_SLOT_USE) coherent buffer SlotUse { uint slot_use[]; };
layout(std430, binding = BIND_COUNTERS) coherent buffer CountersBlock { Counters counters; };
layout(std430, binding = BIND_CELLS) readonly buffer Cells { uint cell_bits[]; };
layout(binding = BIND_CELLS_TEX, r32ui) uniform readonly restrict uimageBuffer cell_tex;  // the same words, for gathers
layout(binding = BIND_PAGES_TEX, r32ui) uniform readonly restrict uimageBuffer page_tex;  // page[], for gathers
layout(std430, binding = BIND_RAY_LIST) buffer RayList { uint ray_list[]; };
layout(std430, binding = BIND_TILE_RANGE) readonly buffer TileRange { vec2 tile_range[]; };
layout(std430, binding = BIND_TILE_LIST) readonly buffer TileList { uint tile_list[]; };
layout(push_constant) uniform PushBlock { RaycastPush pc; };

// The frame's FRAME_* flags, fixed per pipeline (VulkanRenderer::pipeline_key) so that the
// compiler removes what the frame does not use.
layout(constant_id = 3) const uint FRAME_FLAGS = 0u;

// The pool as a 3D image atlas: hardware trilinear filtering (texel centres at +0.5). The
// position is snapped to 1/256 texel (the subtexel precision GPUs filter at): with the atlas's
// power-of-two extents (DevicePool) the normalised coordinate is then exact, so a sample reads
// the same value whichever slot holds its brick, and a converged frame does not depend on what
// the pool held before.
//
// Iso frames interpolate by hand from the 8 corners instead: the crossing t* divides by the
// difference of two samples, and hardware filtering (8-bit weights, and on lavapipe an 8-bit
// result for 8-bit formats) moves it by up to a step where that difference is small, and the
// gradient with it (31-41 dB against the reference; by hand, as the texel buffer, >= 50 dB).
float sample_brick(uint slot, vec3 slot_base, vec3 p) {
  if (((FRAME_FLAGS & FRAME_MODE_MASK) >> FRAME_MODE_SHIFT) == MODE_ISO) {
    const float S = float(BRICK + 2u * GHOST);
    vec3 i0f = clamp(floor(p), vec3(0.0), vec3(S - 2.0));
    vec3 f = p - i0f;
    ivec3 o = ivec3(slot_base + i0f);
    float c000 = texelFetch(pool, o, 0).r, c100 = texelFetch(pool, o + ivec3(1, 0, 0), 0).r;
    float c010 = texelFetch(pool, o + ivec3(0, 1, 0), 0).r, c110 = texelFetch(pool, o + ivec3(1, 1, 0), 0).r;
    float c001 = texelFetch(pool, o + ivec3(0, 0, 1), 0).r, c101 = texelFetch(pool, o + ivec3(1, 0, 1), 0).r;
    float c011 = texelFetch(pool, o + ivec3(0, 1, 1), 0).r, c111 = texelFetch(pool, o + ivec3(1, 1, 1), 0).r;
    // The texel buffer's order of operations (raycast_buffer.comp): z, then y, then x.
    vec4 c = mix(vec4(c000, c100, c010, c110), vec4(c001, c101, c011, c111), f.z);
    vec2 cy = mix(c.xy, c.zw, f.y);
    return mix(cy.x, cy.y, f.x);
  }
  vec3 q = floor(p * 256.0 + 0.5) * (1.0 / 256.0);
  return textureLod(pool, (slot_base + q + 0.5) * fr.pool_inv.xyz, 0.0).r;
}

// MIP and MinIP's samples (raycast_buffer.comp): the atlas filters normalised values.
const float RAW_UNIT = 1.0;
float sample_brick_raw(uint slot, vec3 slot_base, vec3 p) { return sample_brick(slot, slot_base, p); }

#include "raycast_body.glsl"
