#pragma once
// What the Vulkan renderer makes of a render brick on the host before it goes to the pool: the
// device format of its values, the texel-buffer pool's corner records, and the value ranges of
// the brick and of its cells that classification reads. CPU-only (tests need no GPU).
#include <vulkan/vulkan.h>

#include <array>
#include <cstddef>
#include <cstdint>

#include "core/dtype.h"

namespace gridleap {

struct VoxelFormat {
  VkFormat format;
  size_t bytes;
  double scale, offset;  // value = texel * scale + offset
};

// Native types go to the pool unconverted except int16, shifted to uint16 so that UNORM maps
// every value exactly (SNORM would fold -32768 onto -32767).
VoxelFormat voxel_format(DType t);

// The buffer pool's record of voxel (x, y, z) of an S^3 brick: the 2x2 values (x + dx, y + dy,
// z), dx fastest (clamped at the slot's far faces, which no sample's lowest corner reaches), so
// that a trilinear sample is two loads, the records at z and z + 1: CPU drivers loop lane by
// lane over every storage-buffer load at divergent addresses, and 8 loads a sample were the
// largest cost of a pass. Records of all 8 corners (one load) were no faster and twice the
// bytes (`git show c7eea3b:docs/bench/render.md`). `bytes` is the value size (1, 2 or 4); out holds 4 S^3 values.
void expand_corners(size_t bytes, const void* in, int S, void* out);

// Raw min and max of n values.
std::array<float, 2> brick_minmax(DType t, const void* p, size_t n);

// Value ranges of the cb^3 cells (edge gpu::CELL) of an S^3 brick with gpu::GHOST ghosts per
// side, quantised conservatively to 16 bits over [vmin, vmin + 65535 / vscale], x fastest, 4 per
// cell: (qmin, qmax) over the local voxels [CELL*c - 1, CELL*c + CELL + 1] of each axis,
// everything a sample inside it interpolates plus one voxel of slack (for gradients, and iso
// pairs across a leapt cell), then (qmin, qmax) over [CELL*c, CELL*c + CELL] (the first cell
// from -1), what a sample inside it interpolates (MIP and MinIP extremes).
constexpr int kCellRangeValues = 4;
void cell_ranges(DType t, const void* p, int S, int cb, double vmin, double vscale, uint16_t* out);

}  // namespace gridleap
