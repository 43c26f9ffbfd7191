#include "core/tf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace gridleap {
namespace {

template <size_t N>
std::array<double, N - 1> interp(const std::vector<std::array<double, N>>& pts, double s) {
  std::array<double, N - 1> out{};
  if (pts.empty()) return out;
  if (s <= pts.front()[0]) {
    for (size_t k = 1; k < N; ++k) out[k - 1] = pts.front()[k];
    return out;
  }
  if (s >= pts.back()[0]) {
    for (size_t k = 1; k < N; ++k) out[k - 1] = pts.back()[k];
    return out;
  }
  size_t i = 1;
  while (i < pts.size() && pts[i][0] < s) ++i;
  const auto& a = pts[i - 1];
  const auto& b = pts[i];
  double w = (b[0] > a[0]) ? (s - a[0]) / (b[0] - a[0]) : 1.0;
  for (size_t k = 1; k < N; ++k) out[k - 1] = a[k] + w * (b[k] - a[k]);
  return out;
}

double num(const nlohmann::json& v, const std::string& where) {
  if (!v.is_number()) throw UsageError(where + ": expected a number");
  double d = v.get<double>();
  if (!std::isfinite(d)) throw UsageError(where + ": not a finite number");
  return d;
}

template <size_t N>
std::vector<std::array<double, N>> points(const nlohmann::json& j, const std::string& where,
                                          bool unit_values) {
  if (!j.is_array()) throw UsageError(where + ": expected an array of points");
  if (j.empty()) throw UsageError(where + ": needs at least one point");
  std::vector<std::array<double, N>> out;
  for (size_t i = 0; i < j.size(); ++i) {
    std::string w = where + "[" + std::to_string(i) + "]";
    if (!j[i].is_array() || j[i].size() != N)
      throw UsageError(w + ": expected " + std::to_string(N) + " numbers");
    std::array<double, N> p;
    for (size_t k = 0; k < N; ++k) p[k] = num(j[i][k], w);
    if (unit_values)
      for (size_t k = 1; k < N; ++k)
        if (p[k] < 0 || p[k] > 1) throw UsageError(w + ": values must lie in [0, 1]");
    if (!out.empty() && p[0] < out.back()[0])
      throw UsageError(w + ": points must be sorted by s");
    out.push_back(p);
  }
  return out;
}

TransferFunction from_paraview(const nlohmann::json& j, const std::string& where) {
  const auto& rgb = j["RGBPoints"];
  if (!rgb.is_array() || rgb.empty() || rgb.size() % 4 != 0)
    throw UsageError(where + ".RGBPoints: expected a flat list of x, r, g, b quadruples");
  std::vector<std::array<double, 4>> raw;
  for (size_t i = 0; i < rgb.size(); i += 4)
    raw.push_back({num(rgb[i], where + ".RGBPoints"), num(rgb[i + 1], where + ".RGBPoints"),
                   num(rgb[i + 2], where + ".RGBPoints"), num(rgb[i + 3], where + ".RGBPoints")});
  std::vector<std::array<double, 2>> oraw;
  if (j.contains("Points")) {
    const auto& p = j["Points"];
    if (!p.is_array() || p.size() % 4 != 0)
      throw UsageError(where + ".Points: expected a flat list of x, a, midpoint, sharpness");
    for (size_t i = 0; i < p.size(); i += 4)
      oraw.push_back({num(p[i], where + ".Points"), num(p[i + 1], where + ".Points")});
  }
  double lo = raw.front()[0], hi = raw.back()[0];
  for (auto& o : oraw) lo = std::min(lo, o[0]), hi = std::max(hi, o[0]);
  TransferFunction tf;
  if (hi > lo) tf.range = std::array<double, 2>{lo, hi};
  double span = hi > lo ? hi - lo : 1.0;
  for (auto& c : raw) tf.colors.push_back({(c[0] - lo) / span, c[1], c[2], c[3]});
  for (auto& o : oraw) tf.opacity.push_back({(o[0] - lo) / span, o[1]});
  if (tf.opacity.empty()) tf.opacity = {{0, 0}, {1, 1}};
  std::sort(tf.colors.begin(), tf.colors.end(), [](auto& a, auto& b) { return a[0] < b[0]; });
  std::sort(tf.opacity.begin(), tf.opacity.end(), [](auto& a, auto& b) { return a[0] < b[0]; });
  return tf;
}

}  // namespace

std::array<double, 3> TransferFunction::color_at(double s) const { return interp(colors, s); }
double TransferFunction::opacity_at(double s) const { return interp(opacity, s)[0]; }

double TransferFunction::max_opacity(double s0, double s1) const {
  s0 = std::clamp(s0, 0.0, 1.0);
  s1 = std::clamp(s1, 0.0, 1.0);
  if (s1 < s0) std::swap(s0, s1);
  double m = std::max(opacity_at(s0), opacity_at(s1));
  for (const auto& p : opacity)
    if (p[0] >= s0 && p[0] <= s1) m = std::max(m, p[1]);
  return m;
}

std::array<double, 2> TransferFunction::effective_range(
    const std::array<double, 2>& dataset_range) const {
  return range ? *range : dataset_range;
}

std::vector<std::array<float, 4>> TransferFunction::bake(int n) const {
  std::vector<std::array<float, 4>> t(n);
  for (int i = 0; i < n; ++i) {
    double s = n > 1 ? double(i) / (n - 1) : 0.0;
    auto c = color_at(s);
    t[i] = {float(c[0]), float(c[1]), float(c[2]), float(opacity_at(s))};
  }
  return t;
}

TransferFunction default_tf() {
  TransferFunction tf;
  tf.colors = {{0, 0, 0, 0}, {1, 1, 1, 1}};
  tf.opacity = {{0, 0}, {1, 1}};
  return tf;
}

TransferFunction tf_from_json(const nlohmann::json& in, const std::string& where) {
  const nlohmann::json* jp = &in;
  if (in.is_array() && in.size() == 1 && in[0].is_object()) jp = &in[0];
  const nlohmann::json& j = *jp;
  if (!j.is_object()) throw UsageError(where + ": expected a JSON object");
  if (j.contains("RGBPoints")) return from_paraview(j, where);
  TransferFunction tf;
  if (j.contains("range")) {
    const auto& r = j["range"];
    if (!r.is_array() || r.size() != 2) throw UsageError(where + ".range: expected [lo, hi]");
    double lo = num(r[0], where + ".range"), hi = num(r[1], where + ".range");
    if (!(hi > lo)) throw UsageError(where + ".range: hi must be greater than lo");
    tf.range = std::array<double, 2>{lo, hi};
  }
  if (!j.contains("colors")) throw UsageError(where + ".colors: missing");
  if (!j.contains("opacity")) throw UsageError(where + ".opacity: missing");
  tf.colors = points<4>(j["colors"], where + ".colors", true);
  tf.opacity = points<2>(j["opacity"], where + ".opacity", true);
  return tf;
}

nlohmann::json tf_to_json(const TransferFunction& tf) {
  nlohmann::json j;
  if (tf.range) j["range"] = {(*tf.range)[0], (*tf.range)[1]};
  j["colors"] = nlohmann::json::array();
  for (auto& c : tf.colors) j["colors"].push_back({c[0], c[1], c[2], c[3]});
  j["opacity"] = nlohmann::json::array();
  for (auto& o : tf.opacity) j["opacity"].push_back({o[0], o[1]});
  return j;
}

std::string tf_digest(const TransferFunction& tf) {
  // FNV-1a over the canonical JSON: stable across runs and platforms.
  std::string s = tf_to_json(tf).dump();
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace gridleap
