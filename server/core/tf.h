#pragma once
// Transfer functions, rendering model section 3.
#include <array>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

namespace gridleap {

struct TransferFunction {
  std::optional<std::array<double, 2>> range;  // without it, the dataset's value range
  std::vector<std::array<double, 4>> colors;   // [s, r, g, b], sorted by s
  std::vector<std::array<double, 2>> opacity;  // [s, a], sorted by s; a per reference step

  // Colour and opacity at normalised value s (linear between points, constant past the ends).
  std::array<double, 3> color_at(double s) const;
  double opacity_at(double s) const;
  // Maximum opacity over s in [s0, s1] (for classifying a brick as empty).
  double max_opacity(double s0, double s1) const;
  // [lo, hi] actually used: `range` or the dataset's.
  std::array<double, 2> effective_range(const std::array<double, 2>& dataset_range) const;
  // Table of n entries {r, g, b, a} at s = i/(n-1).
  std::vector<std::array<float, 4>> bake(int n = 1024) const;
};

// The grey ramp used without --tf: colour and opacity rise linearly from 0 to 1.
TransferFunction default_tf();

// Accepts the model's form or a ParaView preset (an object with RGBPoints and optionally
// Points, or an array holding one). Throws UsageError naming `where` and the bad field.
TransferFunction tf_from_json(const nlohmann::json& j, const std::string& where = "tf");
nlohmann::json tf_to_json(const TransferFunction& tf);
// A short hex digest of the TF's canonical JSON, for headers and caches.
std::string tf_digest(const TransferFunction& tf);

}  // namespace gridleap
