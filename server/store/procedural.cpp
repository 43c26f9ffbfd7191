#include "store/procedural.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <immintrin.h>
#include <type_traits>
#include <vector>

#include "core/error.h"
#include "store/downsample.h"

namespace gridleap {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Power-8 Mandelbulb escape time without trigonometry (the polynomial form of the
// spherical-coordinate iteration with y as the polar axis). The field spans [-1.2, 1.2]^3.
constexpr int kBulbIterations = 10;
constexpr double kBulbExtent = 1.2;

inline uint8_t mandelbulb(double px, double py, double pz) {
  double x = px, y = py, z = pz;
  int it = 0;
  for (; it < kBulbIterations; ++it) {
    double x2 = x * x, y2 = y * y, z2 = z * z;
    if (x2 + y2 + z2 > 4.0) break;
    double x4 = x2 * x2, y4 = y2 * y2, z4 = z2 * z2;
    double k3 = x2 + z2;
    double k1 = x4 + y4 + z4 - 6.0 * y2 * z2 - 6.0 * x2 * y2 + 2.0 * z2 * x2;
    double k4 = x2 - y2 + z2;
    double nx, ny, nz;
    if (k3 > 0) {
      double k2 = 1.0 / std::sqrt(k3 * k3 * k3 * k3 * k3 * k3 * k3);
      nx = 64.0 * x * y * z * (x2 - z2) * k4 * (x4 - 6.0 * x2 * z2 + z4) * k1 * k2;
      ny = -16.0 * y2 * k3 * k4 * k4 + k1 * k1;
      nz = -8.0 * y * k4 * (x4 * x4 - 28.0 * x4 * x2 * z2 + 70.0 * x4 * z4 - 28.0 * x2 * z2 * z4 + z4 * z4) *
           k1 * k2;
    } else {  // on the polar axis the azimuth is undefined; the power is r^8 along +y
      nx = 0;
      ny = k1 * k1;
      nz = 0;
    }
    x = px + nx;
    y = py + ny;
    z = pz + nz;
  }
  // Points that escape at once are empty space (0), so renders show the bulb and its nested
  // escape-time shells rather than a haze filling the box.
  if (it >= kBulbIterations) return 255;
  return it <= 1 ? 0 : uint8_t((it - 1) * 255 / kBulbIterations);
}

// mandelbulb() for a row of points (xs[i], y, z), four at a time in AVX2 lanes: the same IEEE
// operations in the same order (no FMA), so the same bytes as the scalar loop, 2-3x sooner.
// A coarse brick generates 8 finer voxels per voxel (kProceduralSupersampleLevels), which makes
// this loop the cost of a procedural frame.
using v4d = double __attribute__((vector_size(32)));
using v4l = int64_t __attribute__((vector_size(32)));

__attribute__((target("avx2"))) void mandelbulb_row_avx2(const double* xs, double py, double pz, int64_t n,
                                                         uint8_t* out) {
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) {
    v4d px;
    std::memcpy(&px, xs + i, sizeof px);
    const v4d pyv = px * 0 + py, pzv = px * 0 + pz;
    v4d x = px, y = pyv, z = pzv;
    v4l it = {0, 0, 0, 0};
    v4l live = {-1, -1, -1, -1};
    for (int k = 0; k < kBulbIterations; ++k) {
      v4d x2 = x * x, y2 = y * y, z2 = z * z;
      live &= ~(x2 + y2 + z2 > 4.0);  // NaN stays live, as in the scalar loop
      if (!(live[0] | live[1] | live[2] | live[3])) break;
      it -= live;
      v4d x4 = x2 * x2, y4 = y2 * y2, z4 = z2 * z2;
      v4d k3 = x2 + z2;
      v4d k1 = x4 + y4 + z4 - 6.0 * y2 * z2 - 6.0 * x2 * y2 + 2.0 * z2 * x2;
      v4d k4 = x2 - y2 + z2;
      v4d k2 = 1.0 / (v4d)_mm256_sqrt_pd((__m256d)(k3 * k3 * k3 * k3 * k3 * k3 * k3));
      v4d nx = 64.0 * x * y * z * (x2 - z2) * k4 * (x4 - 6.0 * x2 * z2 + z4) * k1 * k2;
      v4d ny = -16.0 * y2 * k3 * k4 * k4 + k1 * k1;
      v4d nz = -8.0 * y * k4 * (x4 * x4 - 28.0 * x4 * x2 * z2 + 70.0 * x4 * z4 - 28.0 * x2 * z2 * z4 + z4 * z4) *
               k1 * k2;
      v4l axis = ~(k3 > 0.0);  // on the polar axis the power is r^8 along +y
      nx = axis ? 0.0 : nx;
      ny = axis ? k1 * k1 : ny;
      nz = axis ? 0.0 : nz;
      x = live ? px + nx : x;
      y = live ? pyv + ny : y;
      z = live ? pzv + nz : z;
    }
    for (int l = 0; l < 4; ++l) {
      int64_t t = it[l];
      out[i + l] = t >= kBulbIterations ? 255 : t <= 1 ? 0 : uint8_t((t - 1) * 255 / kBulbIterations);
    }
  }
  for (; i < n; ++i) out[i] = mandelbulb(xs[i], py, pz);
}

void mandelbulb_row(const double* xs, double py, double pz, int64_t n, uint8_t* out) {
  if (__builtin_cpu_supports("avx2")) return mandelbulb_row_avx2(xs, py, pz, n, out);
  for (int64_t i = 0; i < n; ++i) out[i] = mandelbulb(xs[i], py, pz);
}

// Marschner and Lobb (1994), fM = 6, alpha = 0.25, on [-1, 1]^3.
inline float marschner_lobb(double x, double y, double z) {
  constexpr double fM = 6, alpha = 0.25;
  double r = std::sqrt(x * x + y * y);
  double rho_r = std::cos(2 * kPi * fM * std::cos(kPi * r / 2));
  return float((1 - std::sin(kPi * z / 2) + alpha * (1 + rho_r)) / (2 * (1 + alpha)));
}

enum class Field { Mandelbulb, MarschnerLobb };

// A coarse voxel is the mean of its children (rendering model section 2), recursively down to
// level 0. All 8^L level-0 samples of a level-L voxel would make a coarse brick cost as much as
// the finest level below it, so the cascade starts from the field point-sampled
// kProceduralSupersampleLevels levels finer: a coarse brick costs 8^k level-0 bricks.

int64_t parse_int(const std::string& spec, const std::string& key, const std::string& v) {
  int64_t out = 0;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc() || p != v.data() + v.size())
    throw UsageError(spec + ": " + key + " '" + v + "' is not an integer");
  return out;
}

class ProceduralSource : public BrickSource {
 public:
  explicit ProceduralSource(const std::string& spec) {
    const std::string prefix = "procedural:";
    GL_CHECK(spec.rfind(prefix, 0) == 0);
    std::string rest = spec.substr(prefix.size());
    std::string name = rest.substr(0, rest.find('?'));
    std::string query = rest.find('?') == std::string::npos ? "" : rest.substr(rest.find('?') + 1);
    if (name == "mandelbulb") {
      field_ = Field::Mandelbulb;
      info_.dtype = DType::U8;
      info_.value_range = {0, 255};
      info_.metadata = {{"field", "mandelbulb"}, {"power", 8}, {"iterations", kBulbIterations},
                        {"extent", {-kBulbExtent, kBulbExtent}}};
    } else if (name == "marschner-lobb") {
      field_ = Field::MarschnerLobb;
      info_.dtype = DType::F32;
      info_.value_range = {0, 1};
      info_.metadata = {{"field", "marschner-lobb"}, {"fM", 6}, {"alpha", 0.25}, {"extent", {-1, 1}}};
    } else {
      throw UsageError(spec + ": unknown procedural field '" + name +
                       "' (expected mandelbulb or marschner-lobb)");
    }
    int64_t size = 256, brick = 64;
    size_t pos = 0;
    while (pos < query.size()) {
      size_t amp = query.find('&', pos);
      std::string kv = query.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
      pos = amp == std::string::npos ? query.size() : amp + 1;
      if (kv.empty()) continue;
      size_t eq = kv.find('=');
      if (eq == std::string::npos) throw UsageError(spec + ": '" + kv + "' is not key=value");
      std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
      if (k == "size")
        size = parse_int(spec, k, v);
      else if (k == "brick")
        brick = parse_int(spec, k, v);
      else
        throw UsageError(spec + ": unknown key '" + k + "' (expected size or brick)");
    }
    if (size < 1 || size > (int64_t(1) << 24)) throw UsageError(spec + ": size must be in 1..16777216");
    if (brick < 16 || brick > 256 || (brick & (brick - 1)))
      throw UsageError(spec + ": brick must be a power of two in 16..256");
    info_.id = name;
    info_.spec = spec;
    info_.dims = {size, size, size};
    info_.spacing = {1, 1, 1};
    info_.levels = compute_levels(info_.dims, info_.spacing, brick);
    info_.disk_brick = 0;
    info_.ghost = 0;
    info_.compression = "procedural";
    info_.file_bytes = 0;
  }

  const SourceInfo& info() const override { return info_; }

  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override {
    check_level(level);
    if (b < 1 || b > 4096 || g < 0 || g > 16)
      throw UsageError(info_.spec + ": render brick " + std::to_string(b) + " ghost " + std::to_string(g) +
                       " out of range");
    const Dims3& n = info_.levels[level].dims;
    Dims3 gr = brick_grid(n, b);
    for (int a = 0; a < 3; ++a)
      if (brick[a] < 0 || brick[a] >= gr[a])
        throw UsageError(info_.spec + ": render brick outside level " + std::to_string(level));
    // The voxels the clamped brick covers, once each, then gathered with the ghost clamp.
    const int64_t len = b + 2 * g;
    Dims3 lo, hi;
    std::vector<int64_t> idx[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::clamp(brick[a] * b - g, int64_t(0), n[a] - 1);
      hi[a] = std::clamp(brick[a] * b - g + len, int64_t(1), n[a]);
      idx[a].resize(size_t(len));
      for (int64_t i = 0; i < len; ++i) idx[a][i] = std::clamp(brick[a] * b - g + i, lo[a], hi[a] - 1) - lo[a];
    }
    if (field_ == Field::Mandelbulb)
      gather<uint8_t>(level, lo, hi, idx, static_cast<uint8_t*>(out));
    else
      gather<float>(level, lo, hi, idx, static_cast<float*>(out));
  }

  std::optional<std::array<double, 2>> brick_range(int, const Dims3&, int, int) override {
    return std::nullopt;
  }

  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override {
    check_level(level);
    const Dims3& n = info_.levels[level].dims;
    for (int a = 0; a < 3; ++a)
      if (lo[a] < 0 || hi[a] > n[a] || lo[a] >= hi[a])
        throw UsageError(info_.spec + ": box is empty or outside level " + std::to_string(level));
    size_t count = size_t((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]));
    if (field_ == Field::Mandelbulb) {
      auto v = box<uint8_t>(level, lo, hi);
      std::memcpy(out, v.data(), count);
    } else {
      auto v = box<float>(level, lo, hi);
      std::memcpy(out, v.data(), count * sizeof(float));
    }
  }

 private:
  void check_level(int level) const {
    if (level < 0 || size_t(level) >= info_.levels.size())
      throw UsageError(info_.spec + ": level " + std::to_string(level) + " out of range (" +
                       std::to_string(info_.levels.size()) + " levels)");
  }
  // Field coordinate of voxel centre i of n: texture coordinate (i + 0.5) / n scaled to the extent.
  double coord(int64_t i, int64_t n) const {
    double u = (double(i) + 0.5) / double(n);
    return field_ == Field::Mandelbulb ? (2 * u - 1) * kBulbExtent : 2 * u - 1;
  }
  template <class T>
  T sample(double x, double y, double z) const {
    if constexpr (std::is_same_v<T, uint8_t>)
      return mandelbulb(x, y, z);
    else
      return marschner_lobb(x, y, z);
  }
  // Voxels [lo, hi) of `level`, x fastest: the field at the voxel centres of a finer level,
  // brought up to this one by the section-2 means (the importer's downsampling).
  template <class T>
  std::vector<T> box(int level, Dims3 lo, Dims3 hi) const {
    const int base = std::max(0, level - kProceduralSupersampleLevels);
    for (int L = level; L > base; --L)
      for (int a = 0; a < 3; ++a)
        if (info_.levels[L].halved[a]) {
          lo[a] *= 2;
          hi[a] = std::min(2 * hi[a], info_.levels[L - 1].dims[a]);
        }
    Dims3 len{hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    std::vector<double> c[3];
    for (int a = 0; a < 3; ++a) {
      c[a].resize(size_t(len[a]));
      for (int64_t i = 0; i < len[a]; ++i) c[a][i] = coord(lo[a] + i, info_.levels[base].dims[a]);
    }
    std::vector<T> v(size_t(len[0] * len[1] * len[2]));
    size_t o = 0;
    for (int64_t k = 0; k < len[2]; ++k)
      for (int64_t j = 0; j < len[1]; ++j)
        if constexpr (std::is_same_v<T, uint8_t>) {
          mandelbulb_row(c[0].data(), c[1][j], c[2][k], len[0], &v[o]);
          o += size_t(len[0]);
        } else {
          for (int64_t i = 0; i < len[0]; ++i) v[o++] = sample<T>(c[0][i], c[1][j], c[2][k]);
        }
    // lo is even on every halved axis, so the box's pairs are the level's children.
    for (int L = base + 1; L <= level; ++L) {
      const auto& h = info_.levels[L].halved;
      Dims3 cl;
      for (int a = 0; a < 3; ++a) cl[a] = h[a] ? (len[a] + 1) / 2 : len[a];
      std::vector<T> next(size_t(cl[0] * cl[1] * cl[2]));
      const size_t slice = size_t(len[0] * len[1]), cslice = size_t(cl[0] * cl[1]);
      for (int64_t K = 0; K < cl[2]; ++K) {
        int64_t z0 = h[2] ? 2 * K : K;
        const T* b = h[2] && z0 + 1 < len[2] ? &v[(z0 + 1) * slice] : nullptr;
        downsample_slice(&v[z0 * slice], b, len[0], len[1], h[0], h[1], &next[K * cslice]);
      }
      v = std::move(next);
      len = cl;
    }
    return v;
  }
  template <class T>
  void gather(int level, const Dims3& lo, const Dims3& hi, const std::vector<int64_t> (&idx)[3], T* out) const {
    std::vector<T> v = box<T>(level, lo, hi);
    const int64_t nx = hi[0] - lo[0], ny = hi[1] - lo[1];
    size_t o = 0;
    for (int64_t k : idx[2])
      for (int64_t j : idx[1])
        for (int64_t i : idx[0]) out[o++] = v[size_t((k * ny + j) * nx + i)];
  }

  Field field_;
  SourceInfo info_;
};

}  // namespace

std::shared_ptr<BrickSource> open_procedural(const std::string& spec) {
  return std::make_shared<ProceduralSource>(spec);
}

}  // namespace gridleap
