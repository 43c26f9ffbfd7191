#pragma once
// Test helpers for the Vulkan renderer tests: an in-memory brick source built straight from the
// rendering model (levels by section 2), a naive double-precision level-0 raycaster written from
// sections 4 and 5 (an oracle independent of the renderer), and a frame loop.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/levels.h"
#include "core/tf.h"
#include "core/volume.h"
#include "render/frame_renderer.h"
#include "render/reference_renderer.h"
#include "render/vulkan_renderer.h"
#include "store/brick_source.h"

namespace gridleap::test {

// uint8 volume held in memory with its levels (model section 2, integer rounding). With
// `own_levels`, a source that brings its own pyramid (model section 12, as an OME-Zarr image):
// those levels, each the mean of the one before over the axes it halves.
class MemorySource : public BrickSource {
 public:
  MemorySource(Dims3 dims, std::array<double, 3> spacing, std::function<double(double, double, double)> f,
               bool ranges_known, int64_t level_brick = 32, std::vector<LevelDesc> own_levels = {})
      : ranges_known_(ranges_known) {
    info_.dims = dims;
    info_.spacing = spacing;
    info_.dtype = DType::U8;
    info_.id = "memory";
    info_.spec = "memory";
    info_.compression = "none";
    info_.levels = compute_levels(dims, spacing, level_brick);
    if (!own_levels.empty()) {
      info_.levels = std::move(own_levels);
      // What store/level_step reads to count a source's own levels.
      info_.metadata["ome_zarr"]["datasets"] = nlohmann::json::array();
      for (size_t L = 0; L < info_.levels.size(); ++L) info_.metadata["ome_zarr"]["datasets"].push_back(L);
    }
    std::vector<uint8_t> l0(size_t(dims[0]) * dims[1] * dims[2]);
    for (int64_t k = 0; k < dims[2]; ++k)
      for (int64_t j = 0; j < dims[1]; ++j)
        for (int64_t i = 0; i < dims[0]; ++i)
          l0[i + dims[0] * (j + dims[1] * k)] = uint8_t(std::clamp(
              std::lround(255.0 * f((i + 0.5) / dims[0], (j + 0.5) / dims[1], (k + 0.5) / dims[2])), 0l, 255l));
    auto mm = std::minmax_element(l0.begin(), l0.end());
    info_.value_range = {double(*mm.first), double(*mm.second)};
    data_.push_back(std::move(l0));
    for (size_t L = 1; L < info_.levels.size(); ++L) {
      const auto& pd = info_.levels[L - 1].dims;
      const auto& nd = info_.levels[L].dims;
      const auto& h = info_.levels[L].halved;
      const auto& prev = data_.back();
      std::vector<uint8_t> cur(size_t(nd[0]) * nd[1] * nd[2]);
      for (int64_t k = 0; k < nd[2]; ++k)
        for (int64_t j = 0; j < nd[1]; ++j)
          for (int64_t i = 0; i < nd[0]; ++i) {
            double sum = 0;
            int n = 0;
            for (int dk = 0; dk < (h[2] ? 2 : 1); ++dk)
              for (int dj = 0; dj < (h[1] ? 2 : 1); ++dj)
                for (int di = 0; di < (h[0] ? 2 : 1); ++di) {
                  int64_t a = h[0] ? 2 * i + di : i, b = h[1] ? 2 * j + dj : j, c = h[2] ? 2 * k + dk : k;
                  if (a >= pd[0] || b >= pd[1] || c >= pd[2]) continue;
                  sum += prev[a + pd[0] * (b + pd[1] * c)];
                  ++n;
                }
            cur[i + nd[0] * (j + nd[1] * k)] = uint8_t(std::floor(sum / n + 0.5));
          }
      data_.push_back(std::move(cur));
    }
  }
  const SourceInfo& info() const override { return info_; }
  uint8_t voxel(int L, int64_t i, int64_t j, int64_t k) const {
    const auto& d = info_.levels[L].dims;
    i = std::clamp<int64_t>(i, 0, d[0] - 1);
    j = std::clamp<int64_t>(j, 0, d[1] - 1);
    k = std::clamp<int64_t>(k, 0, d[2] - 1);
    return data_[L][i + d[0] * (j + d[1] * k)];
  }
  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override {
    auto* o = static_cast<uint8_t*>(out);
    int s = b + 2 * g;
    for (int k = 0; k < s; ++k)
      for (int j = 0; j < s; ++j)
        for (int i = 0; i < s; ++i)
          o[i + s * (j + s * k)] = voxel(level, brick[0] * b - g + i, brick[1] * b - g + j, brick[2] * b - g + k);
    ++reads;
  }
  std::optional<std::array<double, 2>> brick_range(int level, const Dims3& brick, int b, int g) override {
    if (!ranges_known_) return std::nullopt;
    int s = b + 2 * g;
    double lo = 1e9, hi = -1e9;
    for (int k = 0; k < s; ++k)
      for (int j = 0; j < s; ++j)
        for (int i = 0; i < s; ++i) {
          double v = voxel(level, brick[0] * b - g + i, brick[1] * b - g + j, brick[2] * b - g + k);
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
    return std::array<double, 2>{lo, hi};
  }
  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override {
    auto* o = static_cast<uint8_t*>(out);
    size_t n = 0;
    for (int64_t k = lo[2]; k < hi[2]; ++k)
      for (int64_t j = lo[1]; j < hi[1]; ++j)
        for (int64_t i = lo[0]; i < hi[0]; ++i) o[n++] = voxel(level, i, j, k);
  }
  std::atomic<int> reads{0};

 private:
  SourceInfo info_;
  std::vector<std::vector<uint8_t>> data_;
  bool ranges_known_;
};

// Level-0 image of the rendering model, in double precision, sampling through read_box.
inline ImageRGBA naive_render(BrickSource& src, const Camera& cam, const TransferFunction& tf,
                              const FrameParams& p) {
  const SourceInfo& info = src.info();
  Dims3 n = info.dims;
  std::vector<double> vox(size_t(n[0]) * n[1] * n[2]);
  {
    std::vector<uint8_t> raw(vox.size() * dtype_size(info.dtype));
    src.read_box(0, {0, 0, 0}, n, raw.data());
    for (size_t i = 0; i < vox.size(); ++i) vox[i] = load_voxel(raw.data(), info.dtype, i);
  }
  auto at = [&](int64_t i, int64_t j, int64_t k) { return vox[i + n[0] * (j + n[1] * k)]; };
  auto trilinear = [&](glm::dvec3 c) {
    int64_t i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = std::clamp(c[a], 0.0, double(n[a] - 1));
      i0[a] = std::min<int64_t>(int64_t(std::floor(c[a])), n[a] - 1);
      f[a] = c[a] - i0[a];
    }
    double r = 0;
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          double w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
          if (w == 0) continue;
          r += w * at(std::min(i0[0] + dx, n[0] - 1), std::min(i0[1] + dy, n[1] - 1), std::min(i0[2] + dz, n[2] - 1));
        }
    return r;
  };
  VolumeGeometry geo = volume_geometry(n, info.spacing);
  auto range = tf.effective_range(info.value_range);
  double Delta = p.step * geo.delta;
  CameraFrame fr = camera_frame(cam);
  ImageRGBA img(p.width, p.height);
  for (int py = 0; py < p.height; ++py)
    for (int px = 0; px < p.width; ++px) {
      Ray ray = camera_ray(cam, fr, px, py, p.width, p.height);
      double t0 = 0, t1 = 1e300;
      for (int a = 0; a < 3; ++a) {
        double ta = (-geo.half[a] - ray.origin[a]) / ray.dir[a], tb = (geo.half[a] - ray.origin[a]) / ray.dir[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
      }
      double C[3] = {0, 0, 0}, A = 0;
      for (int64_t k = 0; t1 > t0; ++k) {
        double t = t0 + (k + 0.5) * Delta;
        if (t >= t1 || A >= p.ert) break;
        glm::dvec3 pos = ray.origin + t * ray.dir;
        glm::dvec3 u = (pos + geo.half) / (2.0 * geo.half);
        glm::dvec3 c = u * glm::dvec3(n[0], n[1], n[2]) - 0.5;
        double v = trilinear(c);
        double s = std::clamp((v - range[0]) / (range[1] - range[0]), 0.0, 1.0);
        double a = tf.opacity_at(s);
        if (a <= 0) continue;
        auto rgb = tf.color_at(s);
        double alpha = 1 - std::pow(1 - a, Delta / geo.delta);
        if (p.shading) {
          glm::dvec3 cc = glm::clamp(c, glm::dvec3(0), glm::dvec3(n[0] - 1, n[1] - 1, n[2] - 1));
          glm::dvec3 g;
          for (int ax = 0; ax < 3; ++ax) {
            glm::dvec3 e(0);
            e[ax] = 1;
            g[ax] = (trilinear(cc + e) - trilinear(cc - e)) / 2 * n[ax] / (2 * geo.half[ax]);
          }
          double gl = glm::length(g);
          if (gl >= 1e-6 * (info.value_range[1] - info.value_range[0])) {
            double nl = std::abs(glm::dot(g, ray.dir)) / gl;
            for (int q = 0; q < 3; ++q) rgb[q] = rgb[q] * (0.3 + 0.7 * nl) + 0.2 * std::pow(nl, 20);
          }
        }
        for (int q = 0; q < 3; ++q) C[q] += (1 - A) * alpha * rgb[q];
        A += (1 - A) * alpha;
      }
      float* o = img.px(px, py);
      o[0] = float(C[0]);
      o[1] = float(C[1]);
      o[2] = float(C[2]);
      o[3] = float(A);
    }
  return img;
}

struct Converged {
  int passes = 0;
  bool converged = false;
  ImageRGBA first, last;
  std::vector<float> first_class;
  PassStats total;
};

inline Converged run_frame(FrameRenderer& r, const Camera& cam, const TransferFunction& tf, const FrameParams& p) {
  Converged c;
  r.begin_frame(cam, tf, p);
  for (int i = 0; i < p.max_passes; ++i) {
    PassStats ps;
    bool done = r.pass(&ps);
    ++c.passes;
    c.total.samples += ps.samples;
    c.total.bricks_loaded += ps.bricks_loaded;
    c.total.bricks_requested += ps.bricks_requested;
    c.total.bricks_evicted += ps.bricks_evicted;
    c.total.requests_dropped += ps.requests_dropped;
    c.total.load_ms += ps.load_ms;
    if (i == 0) {
      c.first = r.image();
      c.first_class = r.class_layer();
    }
    if (done) {
      c.converged = true;
      break;
    }
  }
  c.last = r.image();
  return c;
}

// A frame of the project's CPU reference renderer (the oracle of the issue), as `p` asks
// (adaptive unless p.full_res: the level choice of model section 12).
struct ReferenceFrame {
  ImageRGBA image;
  std::vector<float> lod;
  uint64_t samples = 0;
};

inline ReferenceFrame reference_frame(std::shared_ptr<BrickSource> src, const Camera& cam, const TransferFunction& tf,
                                      const FrameParams& p) {
  RendererConfig cfg;
  cfg.engine = Engine::Reference;
  cfg.threads = 2;
  cfg.pool_mb = 64;
  auto r = make_reference_renderer(std::move(src), cfg);
  Converged c = run_frame(*r, cam, tf, p);
  GL_CHECK(c.converged);
  return {c.last, r->lod_layer(), c.total.samples};
}

// The reference's full-resolution image (model section 7: the image the model defines).
inline ImageRGBA reference_render(std::shared_ptr<BrickSource> src, const Camera& cam, const TransferFunction& tf,
                                  FrameParams p) {
  p.full_res = true;
  p.debug = DebugView::None;
  return reference_frame(std::move(src), cam, tf, p).image;
}

// The floors the Vulkan renderer's images hold against the reference (docs/testing.md), over
// the pixels the volume covers (psnr_rgb8_covered): at full resolution, and for adaptive frames
// against the reference's adaptive frame. The injected faults of tests/mutation/run.py fall
// below them. The texel buffer interpolates in float (55 dB); the atlas samples on a grid of
// 1/256 texel (the subtexel precision GPUs filter at: sample_brick in shaders/raycast.comp), which
// costs 51-59 dB on sharp data (Mandelbulb), hence its lower full-resolution floor.
inline double full_res_floor_db() {
  const char* l = std::getenv("GRIDLEAP_TEST_POOL_LAYOUT");
  return l && std::string(l) == "atlas" ? 48.0 : 55.0;
}
inline constexpr double kAdaptiveFloorDb = 45.0;

// A smooth field with structure at several scales: two blobs and a shell.
// The Vulkan tests' renderer: validation on (any message fails the frame), a small pool, and
// first passes that wait for the background classification: with the default bounded wait, a
// loaded machine (sanitizers, pipelines compiling beside it) leaves more bricks unclassified,
// and so coarser, in one renderer's first pass than in another's.
// The pool layout comes from GRIDLEAP_TEST_POOL_LAYOUT (auto, buffer, atlas): ctest runs every
// Vulkan test once with each layout (tests/CMakeLists.txt).
inline RendererConfig vcfg(int brick = 32) {
  RendererConfig c;
  if (const char* l = std::getenv("GRIDLEAP_TEST_POOL_LAYOUT"); l && *l)
    c.pool_layout = parse_pool_layout(l, "GRIDLEAP_TEST_POOL_LAYOUT");
  c.classify_wait_ms = -1;
  c.page_wait_ms = -1;  // passes wait for their bricks: pass counts independent of timing
  c.brick = brick;
  c.validation = true;
  c.pool_mb = 16;
  c.threads = 2;
  return c;
}

inline double blobs(double x, double y, double z) {
  auto g = [](double dx, double dy, double dz, double s) { return std::exp(-(dx * dx + dy * dy + dz * dz) / (2 * s * s)); };
  double r = std::sqrt((x - 0.5) * (x - 0.5) + (y - 0.5) * (y - 0.5) + (z - 0.5) * (z - 0.5));
  double shell = std::exp(-std::pow((r - 0.38) / 0.04, 2));
  return std::min(1.0, 0.8 * g(x - 0.35, y - 0.45, z - 0.5, 0.12) + 0.9 * g(x - 0.65, y - 0.6, z - 0.45, 0.08) +
                           0.5 * shell * (0.6 + 0.4 * std::sin(14 * x)));
}

inline TransferFunction test_tf() {
  TransferFunction tf;
  tf.colors = {{0.0, 0.1, 0.2, 0.9}, {0.5, 0.9, 0.5, 0.1}, {1.0, 1.0, 1.0, 1.0}};
  tf.opacity = {{0.0, 0.0}, {0.15, 0.0}, {0.5, 0.05}, {1.0, 0.3}};
  return tf;
}

}  // namespace gridleap::test
