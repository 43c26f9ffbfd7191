#pragma once
// Procedural volumes behind the BrickSource interface: no disk, every voxel evaluated on request.
// Level L of a field of size N is the field sampled at the voxel centres of level L, whose dims
// come from compute_levels({N, N, N}, {1, 1, 1}, brick).
#include <memory>
#include <string>

#include "store/brick_source.h"

namespace gridleap {

// "procedural:mandelbulb?size=N" (uint8, [0, 255]) or "procedural:marschner-lobb?size=N"
// (float32, [0, 1]); optional "&brick=B" (16..256) sets where the levels stop (default 64).
// UsageError on an unknown field, key or bad number.
std::shared_ptr<BrickSource> open_procedural(const std::string& spec);

}  // namespace gridleap
