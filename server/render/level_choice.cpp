#include "render/level_choice.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/volume.h"
#include "store/level_step.h"

namespace gridleap {

LevelChoice::LevelChoice(const SourceInfo& info, const Camera& cam, const FrameParams& p) {
  const int nl = std::max<int>(1, int(info.levels.size()));
  const double inf = std::numeric_limits<double>::infinity();
  const double delta = volume_geometry(info.dims, info.spacing).delta;
  from_.assign(size_t(nl), inf);
  stride_.assign(size_t(nl), 0);
  from_[0] = 0.0;
  for (int L = 1; L < nl; ++L) {
    double rel = level_step(info, L);  // delta_L / delta
    // 1e-9: a ratio of exactly 2^n computed in floating point stays 2^n.
    stride_[size_t(L)] = std::clamp(int(std::floor(std::log2(rel) + 1e-9)), 0, L);
    if (p.full_res) continue;
    double dl = rel * delta;
    if (p.modes.slice || cam.projection == Projection::Orthographic) {
      // phi = height / H at every t: the level is chosen once for the frame. A slice is the
      // orthographic view of height w H / W (model section 11).
      double height = p.modes.slice ? p.modes.slice->width * p.height / p.width : cam.height;
      if (dl <= p.pixel_error * height / p.height) from_[size_t(L)] = 0.0;
    } else {
      // delta_L <= pixel_error * 2 t tan(fov_y / 2) / H  <=>  t >= from.
      double per_t = p.pixel_error * 2.0 * std::tan(cam.fov_y * M_PI / 360.0) / p.height;
      from_[size_t(L)] = dl / per_t;
    }
  }
}

int LevelChoice::level_at(double t) const {
  int L = 0;
  for (int q = 1; q < levels(); ++q)
    if (t >= from_[size_t(q)]) L = q;
  return L;
}

double LevelChoice::until(int L) const {
  double u = std::numeric_limits<double>::infinity();
  for (int q = L + 1; q < levels(); ++q) u = std::min(u, from_[size_t(q)]);
  return u;
}

}  // namespace gridleap
