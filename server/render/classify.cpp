#include "render/classify.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "gridleap_shared.h"

namespace gridleap {

void Classify::set(const TransferFunction& tf, std::array<double, 2> range) {
  tf_ = tf;
  lo_ = range[0];
  hi_ = range[1];
  auto baked = tf.bake(int(gpu::TF_ENTRIES));
  nonzero_.assign(baked.size() + 1, 0);
  for (size_t k = 0; k < baked.size(); ++k) nonzero_[k + 1] = nonzero_[k] + (baked[k][3] > 0 ? 1 : 0);
}

void Classify::set_rule(Rule r, double iso) {
  rule_ = r;
  iso_ = iso;
}

double Classify::normalised(double v) const { return std::clamp(norm(v), 0.0, 1.0); }

bool Classify::visible(double vmin, double vmax) const {
  if (rule_ == Rule::All) return true;
  if (rule_ == Rule::Iso) {
    // The ranges are conservative bounds of the values; a crossing needs the iso value inside.
    double slack = 1e-6 * (std::abs(vmin) + std::abs(vmax) + std::abs(iso_)) + 1e-30;
    return std::min(vmin, vmax) - slack <= iso_ && iso_ <= std::max(vmin, vmax) + slack;
  }
  const int n = int(gpu::TF_ENTRIES);
  double x0 = std::clamp(norm(vmin), 0.0, 1.0) * (n - 1), x1 = std::clamp(norm(vmax), 0.0, 1.0) * (n - 1);
  if (x0 > x1) std::swap(x0, x1);
  int i0 = std::clamp(int(std::floor(x0 - 1e-3)), 0, n - 1);
  int i1 = x1 <= 0 ? 0 : std::clamp(int(std::ceil(x1 + 1e-3)), 0, n - 1);
  if (rule_ == Rule::Max) i0 = 0;
  if (rule_ == Rule::Min) i1 = n - 1;
  return nonzero_[size_t(i1) + 1] > nonzero_[size_t(i0)];
}

}  // namespace gridleap
