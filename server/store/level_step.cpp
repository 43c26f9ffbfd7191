#include "store/level_step.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace gridleap {

int own_levels(const SourceInfo& info) {
  auto it = info.metadata.find("ome_zarr");
  if (it == info.metadata.end() || !it->contains("datasets")) return 1;
  return std::max(1, int(it->at("datasets").size()));
}

double level_step(const SourceInfo& info, int level) {
  GL_CHECK(level >= 0 && size_t(level) < info.levels.size());
  const int own = std::min(own_levels(info), int(info.levels.size()));
  if (level >= own) return level_step(info, own - 1) * std::ldexp(1.0, level - own + 1);
  const VolumeGeometry geo = volume_geometry(info.dims, info.spacing);
  const Dims3& d = info.levels[level].dims;
  double edge = std::min({2 * geo.half.x / double(d[0]), 2 * geo.half.y / double(d[1]), 2 * geo.half.z / double(d[2])});
  return edge / geo.delta;
}

}  // namespace gridleap
