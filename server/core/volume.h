#pragma once
// A volume placed in the world (rendering model section 1) and its metadata.
#include <array>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/dtype.h"
#include "core/levels.h"

namespace gridleap {

struct VolumeInfo {
  Dims3 dims{};
  DType dtype = DType::U8;
  std::array<double, 3> spacing{1, 1, 1};
  std::array<double, 2> value_range{0, 1};  // min and max over level 0
  nlohmann::json metadata = nlohmann::json::object();  // e.g. NIfTI affine, scl_slope
};

// World placement: box [-half, +half], largest side 1.
struct VolumeGeometry {
  glm::dvec3 half{0.5};
  double delta = 0;  // reference step: world size of the smallest level-0 voxel edge
};

inline VolumeGeometry volume_geometry(const Dims3& dims, const std::array<double, 3>& spacing) {
  glm::dvec3 P(dims[0] * spacing[0], dims[1] * spacing[1], dims[2] * spacing[2]);
  double m = std::max(P.x, std::max(P.y, P.z));
  VolumeGeometry g;
  g.half = P / (2.0 * m);
  g.delta = std::min(2 * g.half.x / dims[0], std::min(2 * g.half.y / dims[1], 2 * g.half.z / dims[2]));
  return g;
}

}  // namespace gridleap
