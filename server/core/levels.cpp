#include "core/levels.h"

#include <algorithm>
#include <limits>

#include "core/error.h"

namespace gridleap {

std::vector<LevelDesc> compute_levels(const Dims3& dims, const std::array<double, 3>& spacing,
                                      int64_t brick) {
  GL_CHECK(brick >= 1);
  std::vector<LevelDesc> levels;
  LevelDesc cur;
  cur.dims = dims;
  levels.push_back(cur);
  auto fits = [&](const LevelDesc& l) {
    return l.dims[0] <= brick && l.dims[1] <= brick && l.dims[2] <= brick;
  };
  while (!fits(levels.back())) {
    const LevelDesc& prev = levels.back();
    std::array<double, 3> nominal;
    for (int a = 0; a < 3; ++a) nominal[a] = spacing[a] * double(int64_t(1) << prev.halvings[a]);
    // Smallest nominal voxel size over the axes longer than 1.
    double smallest = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a)
      if (prev.dims[a] > 1) smallest = std::min(smallest, nominal[a]);
    LevelDesc next = prev;
    bool any = false;
    for (int a = 0; a < 3; ++a) {
      next.halved[a] = prev.dims[a] > 1 && nominal[a] < 2.0 * smallest;
      if (next.halved[a]) {
        next.dims[a] = (prev.dims[a] + 1) / 2;
        next.halvings[a] = prev.halvings[a] + 1;
        any = true;
      }
    }
    GL_CHECK(any);  // the axis with the smallest nominal size always halves
    levels.push_back(next);
  }
  return levels;
}

}  // namespace gridleap
