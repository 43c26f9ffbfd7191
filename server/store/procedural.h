#pragma once
// Procedural volumes behind the BrickSource interface: no disk, every voxel evaluated on request.
// Level 0 of a field of size N is the field sampled at its voxel centres; level L (dims from
// compute_levels({N, N, N}, {1, 1, 1}, brick)) is built from it by the means of rendering model
// section 2, starting kProceduralSupersampleLevels levels finer: exact up to that level, and
// from the field sampled that many levels finer above it (docs/rendering.md).
#include <memory>
#include <string>

#include "store/brick_source.h"

namespace gridleap {

// How many levels finer than a coarse voxel the field is sampled: 2^k samples per axis.
inline constexpr int kProceduralSupersampleLevels = 1;

// "procedural:mandelbulb?size=N" (uint8, [0, 255]) or "procedural:marschner-lobb?size=N"
// (float32, [0, 1]); optional "&brick=B" (16..256) sets where the levels stop (default 64).
// UsageError on an unknown field, key or bad number.
std::shared_ptr<BrickSource> open_procedural(const std::string& spec);

}  // namespace gridleap
