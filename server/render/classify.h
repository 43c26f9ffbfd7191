#pragma once
// Emptiness of value ranges under a transfer function (design reference section 3.3), judged on
// the baked table the shader reads. CPU-only (tests need no GPU).
#include <array>
#include <cstdint>
#include <vector>

#include "core/tf.h"

namespace gridleap {

// A sample of value s reads table entry round(x), x = s (TF_ENTRIES - 1), which lies between
// floor(x) and ceil(x). The test widens [x0, x1] by 1e-3 entries for the shader's float
// rounding, except at an end the range clamps to: values at or below the TF's low end map to
// exactly 0 there too, so a zero background next to a ramp starting at 0 stays empty.
class Classify {
 public:
  // tf over the value range [range[0], range[1]] (the TF's effective range).
  void set(const TransferFunction& tf, std::array<double, 2> range);
  // What "visible" means in the frame's mode (rendering model section 8): for emission-absorption
  // non-zero opacity; for iso a range that holds the iso value (data units); for MIP, MinIP and
  // slices everything; for MIP (Max) non-zero opacity at or below vmax, for MinIP (Min) at or
  // above vmin: a MIP shows a(m) and its m can only rise, so a range whose every value up to its
  // largest has zero opacity cannot change the picture, whatever it does to m (where it would
  // become m, a(m) = 0 either way). Visible MIP and MinIP cells are leapt by their extremes.
  enum class Rule { Opacity, Iso, All, Max, Min };
  void set_rule(Rule r, double iso = 0);
  bool visible(double vmin, double vmax) const;
  Rule rule() const { return rule_; }
  // s of model section 3, clamped to [0, 1].
  double normalised(double v) const;
  bool empty(double vmin, double vmax) const { return !visible(vmin, vmax); }
  const TransferFunction& tf() const { return tf_; }

 private:
  double norm(double v) const { return hi_ > lo_ ? (v - lo_) / (hi_ - lo_) : 0.0; }
  TransferFunction tf_;
  double lo_ = 0, hi_ = 1;
  Rule rule_ = Rule::Opacity;
  double iso_ = 0;
  std::vector<uint32_t> nonzero_;  // [i]: entries before i with non-zero opacity (TF_ENTRIES + 1)
};

}  // namespace gridleap
