#include "render/cell_words.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "gridleap_shared.h"
#include "render/brick_data.h"
#include "render/empty_radius.h"

namespace gridleap {

namespace {
constexpr size_t kPerWord = 32 / gpu::CELL_BITS;
}  // namespace

CellWords::CellWords(int brick, std::array<double, 2> value_range) {
  GL_CHECK(brick % int(gpu::CELL) == 0);
  cb_ = brick / int(gpu::CELL);
  ncells_ = size_t(cb_) * cb_ * cb_;
  cwords_ = (ncells_ * gpu::CELL_BITS + 31) / 32 + 1;  // and the brick's span of extremes
  q_min_ = value_range[0];
  double q_span = value_range[1] - value_range[0];
  q_scale_ = q_span > 0 ? 65535.0 / q_span : 0.0;
}

void CellWords::write(const uint16_t* q, const Classify* cls, Mode mode, uint32_t* w) const {
  std::fill(w, w + cwords_, 0u);
  if (!cls) return;  // radius 0: every cell visible
  if (mode == Mode::Mip || mode == Mode::Minip) return write_extremes(q, *cls, mode == Mode::Mip, w);
  double step = q_scale_ > 0 ? 1.0 / q_scale_ : 0.0;
  std::vector<uint8_t> vis(ncells_);
  for (size_t c = 0; c < ncells_; ++c)
    vis[c] = cls->visible(q_min_ + q[kCellRangeValues * c] * step, q_min_ + q[kCellRangeValues * c + 1] * step);
  std::vector<uint8_t> d = empty_radius(vis, cb_, uint8_t(gpu::CELL_RADIUS_MAX));
  for (size_t c = 0; c < ncells_; ++c) w[c / kPerWord] |= uint32_t(d[c]) << (gpu::CELL_BITS * (c % kPerWord));
}

// MIP and MinIP: each cell's largest (smallest) normalised value, rounded up (down) to one of
// CELL_RADIUS_MAX - 1 steps of the brick's span of such values (the slot's last word), so that
// the shader leaps a cell, or the whole brick, that cannot change a ray's extreme. The end value
// (MIP 0, MinIP CELL_RADIUS_MAX) marks a cell the TF makes invisible under the mode's rule
// (Classify::Rule::Max, Min), which every ray leaps.
void CellWords::write_extremes(const uint16_t* q, const Classify& cls, bool mip, uint32_t* w) const {
  double step = q_scale_ > 0 ? 1.0 / q_scale_ : 0.0;
  const uint32_t top = gpu::CELL_RADIUS_MAX;
  std::vector<double> s(ncells_, -1.0);  // the visible cells' extremes, -1 for invisible ones
  double lo = 1.0, hi = 0.0;
  for (size_t c = 0; c < ncells_; ++c) {
    // The range of what a sample in the cell reads: an extreme needs no slack.
    double vlo = q_min_ + q[kCellRangeValues * c + 2] * step, vhi = q_min_ + q[kCellRangeValues * c + 3] * step;
    if (!cls.visible(vlo, vhi)) continue;
    s[c] = cls.normalised(mip ? vhi : vlo);
    lo = std::min(lo, s[c]);
    hi = std::max(hi, s[c]);
  }
  if (lo > hi) lo = hi = mip ? 0.0 : 1.0;  // no visible cell
  // 16-bit unorms, widened outwards: the bounds the shader reads.
  uint32_t lo16 = uint32_t(std::clamp(std::floor(lo * 65535.0 + 1e-9), 0.0, 65535.0));
  uint32_t hi16 = uint32_t(std::clamp(std::ceil(hi * 65535.0 - 1e-9), 0.0, 65535.0));
  w[cwords_ - 1] = lo16 | (hi16 << 16);
  const double qlo = lo16 / 65535.0, qspan = (hi16 - lo16) / 65535.0, steps = double(top - 1);
  for (size_t c = 0; c < ncells_; ++c) {
    uint32_t e = mip ? 0u : top;
    if (s[c] >= 0) {
      // Exact steps stay; the shader's float s may pass the bound by a rounding error, which
      // moves an extreme by as much.
      // Steps on a square (gridleap_shared.h): the smallest MIP q, the largest MinIP q, whose
      // bound holds the extreme.
      double u = qspan > 0 ? std::clamp((s[c] - qlo) / qspan, 0.0, 1.0) : 0.0;
      double x = (mip ? 1.0 - std::sqrt(1.0 - u) : std::sqrt(u)) * steps;
      e = mip ? 1u + uint32_t(std::clamp(std::ceil(x - 1e-9), 0.0, steps))
              : uint32_t(std::clamp(std::floor(x + 1e-9), 0.0, steps));
    }
    w[c / kPerWord] |= e << (gpu::CELL_BITS * (c % kPerWord));
  }
}

void CellWords::visible(const uint32_t* w, Mode mode, std::vector<uint8_t>& vis) const {
  // MIP and MinIP cells hold extremes, not radii: invisible is the end value, every other cell
  // may change a ray's extreme.
  const uint32_t invisible = mode == Mode::Mip ? 0u : mode == Mode::Minip ? gpu::CELL_RADIUS_MAX : ~0u;
  for (size_t c = 0; c < ncells_; ++c) {
    uint32_t bits = (w[c / kPerWord] >> (gpu::CELL_BITS * (c % kPerWord))) & gpu::CELL_RADIUS_MAX;
    vis[c] = invisible == ~0u ? bits == 0 : bits != invisible;
  }
}

}  // namespace gridleap
