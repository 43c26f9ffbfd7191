#pragma once
// Levels of detail, exactly as section 2 of the rendering model defines them.
#include <array>
#include <cstdint>
#include <vector>

namespace gridleap {

using Dims3 = std::array<int64_t, 3>;

struct LevelDesc {
  Dims3 dims{};                   // voxels per axis at this level
  std::array<bool, 3> halved{};   // whether each axis was halved going from level-1 to this one
  std::array<int, 3> halvings{};  // times each axis has been halved since level 0
};

// Level 0 first; stops once every axis of the coarsest level is at most `brick`.
std::vector<LevelDesc> compute_levels(const Dims3& dims, const std::array<double, 3>& spacing,
                                      int64_t brick);

// Number of bricks of edge `brick` per axis covering `dims`.
inline Dims3 brick_grid(const Dims3& dims, int64_t brick) {
  return {(dims[0] + brick - 1) / brick, (dims[1] + brick - 1) / brick,
          (dims[2] + brick - 1) / brick};
}
inline int64_t brick_count(const Dims3& dims, int64_t brick) {
  Dims3 g = brick_grid(dims, brick);
  return g[0] * g[1] * g[2];
}

}  // namespace gridleap
