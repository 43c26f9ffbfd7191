// The reference renderer against expectations computed here, independently of it: analytic
// compositing of constant volumes, trilinear values of linear ramps, ray generation and box
// entry from the model's formulas, Blinn-Phong of known gradients.
#include "render/reference_renderer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <functional>
#include <limits>

#include "core/error.h"
#include "render/frame_renderer.h"

using namespace gridleap;

namespace {

// A level-0 volume defined by a function of the voxel index, read through the BrickSource
// interface exactly as the contract says (clamp to edge, x fastest). It stores nothing, so it can
// stand for volumes far larger than memory.
class FnSource final : public BrickSource {
 public:
  FnSource(Dims3 dims, std::function<double(int64_t, int64_t, int64_t)> f,
           std::array<double, 3> spacing = {1, 1, 1}, DType dt = DType::F32,
           std::array<double, 2> range = {0, 1})
      : f_(std::move(f)) {
    info_.dims = dims;
    info_.spacing = spacing;
    info_.dtype = dt;
    info_.value_range = range;
    info_.id = "fn";
    info_.spec = "fn";
  }
  const SourceInfo& info() const override { return info_; }
  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override {
    EXPECT_EQ(level, 0);
    if (fail) throw Error("fn: read failed");
    ++bricks_read;
    int64_t e = b + 2 * g;
    size_t idx = 0;
    for (int64_t z = 0; z < e; ++z)
      for (int64_t y = 0; y < e; ++y)
        for (int64_t x = 0; x < e; ++x, ++idx) {
          int64_t p[3] = {brick[0] * b - g + x, brick[1] * b - g + y, brick[2] * b - g + z};
          for (int a = 0; a < 3; ++a) p[a] = std::clamp<int64_t>(p[a], 0, info_.dims[a] - 1);
          store(out, idx, f_(p[0], p[1], p[2]));
        }
  }
  std::optional<std::array<double, 2>> brick_range(int, const Dims3&, int, int) override {
    return std::nullopt;
  }
  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override {
    size_t idx = 0;
    for (int64_t z = lo[2]; z < hi[2]; ++z)
      for (int64_t y = lo[1]; y < hi[1]; ++y)
        for (int64_t x = lo[0]; x < hi[0]; ++x) store(out, idx++, f_(x, y, z));
  }
  std::atomic<uint64_t> bricks_read{0};
  std::atomic<bool> fail{false};

 private:
  void store(void* out, size_t i, double v) const {
    switch (info_.dtype) {
      case DType::U8: static_cast<uint8_t*>(out)[i] = uint8_t(v); break;
      case DType::U16: static_cast<uint16_t*>(out)[i] = uint16_t(v); break;
      case DType::I16: static_cast<int16_t*>(out)[i] = int16_t(v); break;
      case DType::F32: static_cast<float*>(out)[i] = float(v); break;
    }
  }
  SourceInfo info_;
  std::function<double(int64_t, int64_t, int64_t)> f_;
};

TransferFunction constant_tf(double r, double g, double b, double a,
                             std::array<double, 2> range = {0, 1}) {
  TransferFunction tf;
  tf.range = range;
  tf.colors = {{0, r, g, b}, {1, r, g, b}};
  tf.opacity = {{0, a}, {1, a}};
  return tf;
}

Camera ortho(glm::dvec3 eye, glm::dvec3 up, double height, glm::dvec3 target = {0, 0, 0}) {
  Camera c;
  c.eye = eye;
  c.target = target;
  c.up = up;
  c.projection = Projection::Orthographic;
  c.height = height;
  return c;
}

// The box entry and exit of a ray, from scratch (slab method, t0 clamped to 0).
bool box_hit(glm::dvec3 o, glm::dvec3 d, glm::dvec3 half, double* t0, double* t1) {
  double lo = 0, hi = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (std::abs(o[a]) > half[a]) return false;
      continue;
    }
    double ta = (-half[a] - o[a]) / d[a], tb = (half[a] - o[a]) / d[a];
    lo = std::max(lo, std::min(ta, tb));
    hi = std::min(hi, std::max(ta, tb));
  }
  *t0 = lo;
  *t1 = hi;
  return hi > lo;
}

int count_samples(double t0, double t1, double dt) {
  int n = 0;
  while (t0 + (n + 0.5) * dt < t1) ++n;
  return n;
}

struct Render {
  ImageRGBA img;
  std::vector<float> depth, lod, cls;
  FrameStats stats;
};

Render render(std::shared_ptr<BrickSource> src, const Camera& cam, const TransferFunction& tf,
              FrameParams p, RendererConfig cfg = {}) {
  cfg.engine = Engine::Reference;
  if (cfg.threads == 0) cfg.threads = 2;
  auto r = make_reference_renderer(src, cfg);
  Render out;
  out.stats = render_frame(*r, cam, tf, p);
  out.img = r->image();
  out.depth = r->depth_layer();
  out.lod = r->lod_layer();
  out.cls = r->class_layer();
  return out;
}

FrameParams params(int w, int h) {
  FrameParams p;
  p.width = w;
  p.height = h;
  return p;
}

}  // namespace

TEST(Reference, ConstantVolumeOrthographicMatchesAnalyticCompositing) {
  // A non-cubic, anisotropic volume: the box and δ come from the model's section 1.
  Dims3 dims{8, 4, 16};
  std::array<double, 3> sp{1, 2, 0.5};
  auto src = std::make_shared<FnSource>(dims, [](auto, auto, auto) { return 0.5; }, sp);
  glm::dvec3 P(8 * 1.0, 4 * 2.0, 16 * 0.5);  // 8, 8, 8: a cube of side 1
  glm::dvec3 half = P / (2 * 8.0);
  double delta = std::min({2 * half.x / 8, 2 * half.y / 4, 2 * half.z / 16});  // 1/16
  ASSERT_DOUBLE_EQ(delta, 1.0 / 16);
  const double a = 0.1, step = 0.5;
  auto tf = constant_tf(0.2, 0.4, 0.6, a);
  FrameParams p = params(6, 5);
  p.step = step;
  p.ert = 1.0;
  Render r = render(src, ortho({0, 0, 3}, {0, 1, 0}, 0.8), tf, p);

  double t0 = 3 - half.z, t1 = 3 + half.z;
  int n = count_samples(t0, t1, step * delta);
  ASSERT_EQ(n, 32);
  double alpha = 1 - std::pow(1 - a, step);
  double A = 1 - std::pow(1 - alpha, n);
  int first_half = 0;
  while (1 - std::pow(1 - alpha, first_half) < 0.5) ++first_half;
  double depth = t0 + (first_half - 0.5) * step * delta;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      const float* px = r.img.px(x, y);
      EXPECT_NEAR(px[3], A, 1e-6);
      EXPECT_NEAR(px[0], 0.2 * A, 1e-6);
      EXPECT_NEAR(px[1], 0.4 * A, 1e-6);
      EXPECT_NEAR(px[2], 0.6 * A, 1e-6);
      EXPECT_NEAR(r.depth[y * p.width + x], depth, 1e-6);
      EXPECT_EQ(r.lod[y * p.width + x], 0.0f);
      EXPECT_EQ(r.cls[y * p.width + x], 3.0f);
    }
  EXPECT_TRUE(r.stats.converged);
  EXPECT_EQ(r.stats.passes, 1);
  EXPECT_EQ(r.stats.total.samples, uint64_t(n) * p.width * p.height);
  EXPECT_EQ(r.stats.total.rays_finished, uint64_t(p.width) * p.height);
}

TEST(Reference, EarlyRayTerminationStopsAccumulation) {
  auto src = std::make_shared<FnSource>(Dims3{16, 16, 16}, [](auto, auto, auto) { return 1.0; });
  const double a = 0.3;
  FrameParams p = params(4, 4);
  p.ert = 0.9;
  Render r = render(src, ortho({2, 0, 0}, {0, 0, 1}, 0.5), constant_tf(1, 1, 1, a), p);
  double alpha = 1 - std::pow(1 - a, 0.5);
  int k = 0;
  double A = 0;
  while (A < 0.9) A += (1 - A) * alpha, ++k;
  ASSERT_LT(k, count_samples(1.5, 2.5, 0.5 / 16));  // terminates before leaving the box
  for (int i = 0; i < 16; ++i) {
    EXPECT_NEAR(r.img.rgba[i * 4 + 3], A, 1e-6);
    EXPECT_EQ(r.cls[i], 2.0f);
  }
  EXPECT_EQ(r.stats.total.samples, uint64_t(k) * 16);

  // ERT at 1: no termination, all samples.
  p.ert = 1.0;
  Render full = render(src, ortho({2, 0, 0}, {0, 0, 1}, 0.5), constant_tf(1, 1, 1, a), p);
  EXPECT_EQ(full.stats.total.samples, uint64_t(count_samples(1.5, 2.5, 0.5 / 16)) * 16);
  EXPECT_GT(full.img.rgba[3], r.img.rgba[3]);
}

TEST(Reference, LinearRampGivesTrilinearValuesWithClampToEdge) {
  // v = x + 2y + 3z is reproduced exactly by trilinear interpolation, away from clamping.
  Dims3 dims{12, 10, 8};
  auto f = [](int64_t x, int64_t y, int64_t z) { return double(x + 2 * y + 3 * z); };
  double vmax = 11 + 18 + 21;
  auto src = std::make_shared<FnSource>(dims, f);
  TransferFunction tf;
  tf.range = std::array<double, 2>{0, vmax};
  tf.colors = {{0, 0, 0, 0}, {1, 1, 1, 1}};  // colour = s
  tf.opacity = {{0, 0.05}, {1, 0.05}};
  FrameParams p = params(9, 7);
  p.ert = 1.0;
  // Rays along -z, some outside the box.
  Camera cam = ortho({0.1, 0.05, 2}, {0, 1, 0}, 1.2, {0.1, 0.05, 0});
  Render r = render(src, cam, tf, p);

  glm::dvec3 half = glm::dvec3(12, 10, 8) / (2.0 * 12);
  double delta = 1.0 / 12, dt = 0.5 * delta;
  double alpha = 1 - std::pow(1 - 0.05, 0.5);
  double aspect = double(p.width) / p.height;
  int hit = 0;
  for (int py = 0; py < p.height; ++py)
    for (int px = 0; px < p.width; ++px) {
      // The model's orthographic ray: f = -z, r = f x up = +x, u = +y.
      glm::dvec3 o = cam.eye + glm::dvec3((2 * (px + 0.5) / p.width - 1) * aspect * 0.6,
                                          (1 - 2 * (py + 0.5) / p.height) * 0.6, 0);
      glm::dvec3 d(0, 0, -1);
      double C = 0, A = 0;
      double t0, t1;
      if (box_hit(o, d, half, &t0, &t1)) {
        for (int k = 0; t0 + (k + 0.5) * dt < t1; ++k) {
          glm::dvec3 q = o + (t0 + (k + 0.5) * dt) * d;
          double c[3];
          for (int a = 0; a < 3; ++a)
            c[a] = std::clamp((q[a] + half[a]) / (2 * half[a]) * dims[a] - 0.5, 0.0,
                              double(dims[a] - 1));
          double s = (c[0] + 2 * c[1] + 3 * c[2]) / vmax;
          C += (1 - A) * alpha * s;
          A += (1 - A) * alpha;
        }
        ++hit;
      }
      const float* got = r.img.px(px, py);
      EXPECT_NEAR(got[0], C, 2e-6) << px << "," << py;
      EXPECT_NEAR(got[3], A, 2e-6) << px << "," << py;
    }
  EXPECT_GT(hit, 10);
  EXPECT_LT(hit, p.width * p.height);
}

TEST(Reference, PerspectiveRaysEnterTheBoxWhereTheModelSays) {
  // An opaque volume: the depth layer is the first sample, t0 + Δ/2, of the model's ray.
  auto src = std::make_shared<FnSource>(Dims3{20, 20, 20}, [](auto, auto, auto) { return 1.0; });
  Camera cam;
  cam.eye = {0.4, -0.3, 1.6};
  cam.target = {0.05, 0, 0};
  cam.up = {0, 1, 0.2};
  cam.fov_y = 50;
  FrameParams p = params(16, 12);
  Render r = render(src, cam, constant_tf(0.3, 0.6, 0.9, 1.0), p);

  glm::dvec3 f = glm::normalize(cam.target - cam.eye);
  glm::dvec3 rr = glm::normalize(glm::cross(f, cam.up));
  glm::dvec3 u = glm::cross(rr, f);
  double th = std::tan(50.0 / 2 * M_PI / 180);
  double dt = 0.5 / 20;
  int hits = 0, misses = 0;
  for (int py = 0; py < p.height; ++py)
    for (int px = 0; px < p.width; ++px) {
      double x = (2 * (px + 0.5) / p.width - 1) * (16.0 / 12) * th;
      double y = (1 - 2 * (py + 0.5) / p.height) * th;
      glm::dvec3 d = glm::normalize(f + x * rr + y * u);
      double t0, t1;
      bool hit = box_hit(cam.eye, d, glm::dvec3(0.5), &t0, &t1) && t0 + 0.5 * dt < t1;
      float depth = r.depth[py * p.width + px];
      const float* c = r.img.px(px, py);
      if (hit) {
        ++hits;
        EXPECT_NEAR(depth, t0 + 0.5 * dt, 1e-5) << px << "," << py;
        EXPECT_FLOAT_EQ(c[3], 1.0f);
        EXPECT_NEAR(c[2], 0.9, 1e-6);
      } else {
        ++misses;
        EXPECT_TRUE(std::isinf(depth)) << px << "," << py;
        EXPECT_EQ(c[3], 0.0f);
        EXPECT_EQ(r.cls[py * p.width + px], 0.0f);
      }
    }
  EXPECT_GT(hits, 20);
  EXPECT_GT(misses, 5);
}

TEST(Reference, ShadingOfALinearRampIsBlinnPhongOfItsGradient) {
  // v = x: gradient +x everywhere (halved but same direction at the clamped edges), n = -x.
  auto src = std::make_shared<FnSource>(Dims3{16, 16, 16},
                                        [](int64_t x, auto, auto) { return double(x); });
  auto tf = constant_tf(0.5, 0.25, 1.0, 0.05, {0, 15});
  FrameParams p = params(5, 5);
  p.shading = true;
  p.ert = 1.0;
  // Looking along (-1, 0, -1)/sqrt2: l = (1, 0, 1)/sqrt2, |n.l| = 1/sqrt2.
  Render r = render(src, ortho({2, 0, 2}, {0, 1, 0}, 0.5), tf, p);
  double ndl = 1 / std::sqrt(2.0);
  double diffuse = 0.3 + 0.7 * ndl, spec = 0.2 * std::pow(ndl, 20);
  const double rgb[3] = {0.5, 0.25, 1.0};
  for (int i = 0; i < 25; ++i) {
    const float* c = &r.img.rgba[i * 4];
    ASSERT_GT(c[3], 0.1f);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c[ch] / c[3], rgb[ch] * diffuse + spec, 1e-5);
  }
  // Head-on along the gradient: |n.l| = 1.
  Render head = render(src, ortho({2, 0, 0}, {0, 1, 0}, 0.5), tf, p);
  for (int i = 0; i < 25; ++i) {
    const float* c = &head.img.rgba[i * 4];
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c[ch] / c[3], rgb[ch] * 1.0 + 0.2, 1e-5);
  }
  // Without shading the colour is the TF's.
  p.shading = false;
  Render flat = render(src, ortho({2, 0, 2}, {0, 1, 0}, 0.5), tf, p);
  for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(flat.img.rgba[ch] / flat.img.rgba[3], rgb[ch], 1e-5);
}

TEST(Reference, ShadingNormalIsTheWorldGradientForAnisotropicVoxels) {
  // v = x + z on 16 x 16 x 8 voxels of spacing (1, 1, 2): a cube whose z voxels are twice as
  // thick, so the world gradient is (16, 0, 8) per unit: n = -(2, 0, 1)/sqrt5, not -(1, 0, 1)/sqrt2.
  auto src = std::make_shared<FnSource>(Dims3{16, 16, 8},
                                        [](int64_t x, auto, int64_t z) { return double(x + z); },
                                        std::array<double, 3>{1, 1, 2}, DType::F32,
                                        std::array<double, 2>{0, 22});
  // Opacity only around v = 11, met in the interior (no clamped differences) by central rays.
  TransferFunction tf;
  tf.range = std::array<double, 2>{0, 22};
  tf.colors = {{0, 0.8, 0.4, 0.2}};
  tf.opacity = {{0, 0}, {0.45, 0}, {0.5, 0.3}, {0.55, 0}};
  FrameParams p = params(3, 3);
  p.shading = true;
  Render r = render(src, ortho({0, 0, 2}, {0, 1, 0}, 0.05), tf, p);
  double ndl = 1 / std::sqrt(5.0);
  double diffuse = 0.3 + 0.7 * ndl, spec = 0.2 * std::pow(ndl, 20);
  const double rgb[3] = {0.8, 0.4, 0.2};
  for (int i = 0; i < 9; ++i) {
    const float* c = &r.img.rgba[i * 4];
    ASSERT_GT(c[3], 0.01f);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c[ch] / c[3], rgb[ch] * diffuse + spec, 1e-5);
  }
}

TEST(Reference, NoShadingWhereTheGradientVanishes) {
  auto src = std::make_shared<FnSource>(Dims3{8, 8, 8}, [](auto, auto, auto) { return 0.5; });
  auto tf = constant_tf(0.5, 0.25, 1.0, 0.2);
  FrameParams p = params(3, 3);
  Render flat = render(src, ortho({0, 0, 2}, {0, 1, 0}, 0.5), tf, p);
  p.shading = true;
  Render shaded = render(src, ortho({0, 0, 2}, {0, 1, 0}, 0.5), tf, p);
  EXPECT_EQ(flat.img.rgba, shaded.img.rgba);
}

TEST(Reference, ImageDoesNotDependOnBrickSizeThreadsOrCacheBound) {
  auto f = [](int64_t x, int64_t y, int64_t z) {
    double dx = x - 40.0, dy = y - 34.0, dz = z - 50.0;
    return std::max(0.0, 255.0 - 3.0 * std::sqrt(dx * dx + dy * dy + dz * dz));
  };
  auto src = std::make_shared<FnSource>(Dims3{80, 72, 100}, f, std::array<double, 3>{1, 1, 1},
                                        DType::U8, std::array<double, 2>{0, 255});
  TransferFunction tf;
  tf.colors = {{0, 0, 0, 1}, {0.5, 1, 0, 0}, {1, 1, 1, 0}};
  tf.opacity = {{0, 0}, {0.3, 0}, {1, 0.4}};
  FrameParams p = params(24, 20);
  p.shading = true;
  Camera cam;
  cam.eye = {1.2, 0.9, 1.5};
  RendererConfig c16, c64, small;
  c16.brick = 16;
  c64.brick = 64;
  c64.threads = 1;
  small.brick = 16;
  small.pool_mb = 1;  // 32 bricks of 16 + ghosts: far fewer than the working set
  small.threads = 3;
  Render a = render(src, cam, tf, p, c16);
  Render b = render(src, cam, tf, p, c64);
  Render s = render(src, cam, tf, p, small);
  EXPECT_EQ(a.img.rgba, b.img.rgba);
  EXPECT_EQ(a.img.rgba, s.img.rgba);
  EXPECT_GT(a.stats.total.working_set_bricks, 64u);
  double sumA = 0;
  for (int i = 0; i < p.width * p.height; ++i) sumA += a.img.rgba[i * 4 + 3];
  EXPECT_GT(sumA, 1.0);  // the sphere is visible
}

TEST(Reference, ReadsOnlyTheBricksRaysReach) {
  // 2048^3 voxels (32 GiB as float) that exist only as a function: a narrow orthographic view
  // down the z axis through the centre needs one column of bricks.
  auto src = std::make_shared<FnSource>(Dims3{2048, 2048, 2048},
                                        [](int64_t x, int64_t y, int64_t z) {
                                          return double((x + y + z) % 7) / 6.0;
                                        });
  FrameParams p = params(2, 2);
  p.step = 4;
  RendererConfig cfg;
  cfg.brick = 16;
  Render r = render(src, ortho({0.001, 0.001, 2}, {0, 1, 0}, 0.01),
                    constant_tf(1, 1, 1, 0.001), p, cfg);
  uint64_t column = 2048 / 16;
  EXPECT_GE(src->bricks_read.load(), column);
  EXPECT_LE(src->bricks_read.load(), 4 * column);
  EXPECT_EQ(r.stats.total.bricks_loaded, src->bricks_read.load());
  EXPECT_GT(r.img.rgba[3], 0.0f);
}

TEST(Reference, ASourceErrorFailsThePassAndALaterFrameRetries) {
  auto src = std::make_shared<FnSource>(Dims3{40, 40, 40}, [](auto, auto, auto) { return 0.5; });
  RendererConfig cfg;
  cfg.brick = 16;
  cfg.threads = 3;
  auto r = make_reference_renderer(src, cfg);
  src->fail = true;
  EXPECT_THROW(render_frame(*r, default_camera(), default_tf(), params(16, 16)), Error);
  src->fail = false;
  FrameStats st = render_frame(*r, default_camera(), default_tf(), params(16, 16));
  EXPECT_TRUE(st.converged);
  EXPECT_GT(r->image().rgba[(8 * 16 + 8) * 4 + 3], 0.0f);
}

TEST(Reference, ClassificationLayerAndDebugView) {
  // Left half of the box empty (opacity 0 below s=0.5), right half dense; the view is wide.
  auto src = std::make_shared<FnSource>(
      Dims3{16, 16, 16}, [](int64_t x, auto, auto) { return x < 8 ? 0.0 : 1.0; });
  TransferFunction tf;
  tf.range = std::array<double, 2>{0, 1};
  tf.colors = {{0, 1, 1, 1}};
  tf.opacity = {{0, 0}, {0.5, 0}, {0.51, 1}};
  FrameParams p = params(8, 1);
  p.debug = DebugView::Classification;
  Render r = render(src, ortho({0, 0, 2}, {0, 1, 0}, 0.5), tf, p);
  // Pixel x centres at (2(px+0.5)/8 - 1) * 8 * 0.25: -1.75 .. 1.75; box is [-0.5, 0.5].
  for (int px = 0; px < 8; ++px) {
    double x = (2 * (px + 0.5) / 8 - 1) * 8 * 0.25;
    float want = std::abs(x) > 0.5 ? 0.0f : (x < -0.03 ? 1.0f : 2.0f);
    EXPECT_EQ(r.cls[px], want) << px;
    const float* c = r.img.px(px, 0);
    if (want == 0) {
      EXPECT_EQ(c[3], 0.0f);
    } else {
      EXPECT_EQ(c[3], 1.0f);
      EXPECT_EQ(c[want == 1 ? 1 : 2], 1.0f);
    }
  }
}

TEST(Reference, RejectsBadParameters) {
  auto src = std::make_shared<FnSource>(Dims3{4, 4, 4}, [](auto, auto, auto) { return 0.0; });
  RendererConfig bad;
  bad.brick = 20;
  EXPECT_THROW(make_reference_renderer(src, bad), UsageError);
  auto r = make_reference_renderer(src, RendererConfig{});
  FrameParams p = params(4, 4);
  p.step = 0;
  EXPECT_THROW(r->begin_frame(default_camera(), default_tf(), p), UsageError);
  p = params(0, 4);
  EXPECT_THROW(r->begin_frame(default_camera(), default_tf(), p), UsageError);
  p = params(4, 4);
  p.ert = 1.5;
  EXPECT_THROW(r->begin_frame(default_camera(), default_tf(), p), UsageError);
  Camera cam = default_camera();
  cam.target = cam.eye;
  EXPECT_THROW(r->begin_frame(cam, default_tf(), params(4, 4)), UsageError);
}

TEST(Reference, StatsJsonHasEveryField) {
  auto src = std::make_shared<FnSource>(Dims3{8, 8, 8}, [](auto, auto, auto) { return 0.5; });
  Render r = render(src, default_camera(), default_tf(), params(4, 4));
  auto j = r.stats.to_json();
  EXPECT_EQ(j["converged"], true);
  EXPECT_EQ(j["passes"], 1);
  ASSERT_EQ(j["per_pass"].size(), 1u);
  for (const char* k : {"raycast_ms", "readback_ms", "io_ms", "decompress_ms", "upload_ms",
                        "classify_ms", "total_ms", "bricks_requested", "requests_dropped",
                        "bricks_loaded", "bricks_evicted", "working_set_bricks",
                        "working_set_bytes", "cache_hits", "cache_misses", "rays_finished",
                        "samples"})
    EXPECT_TRUE(j["total"].contains(k)) << k;
  EXPECT_EQ(j["total"]["samples"], j["per_pass"][0]["samples"]);

  PassStats a, b;
  a.samples = 3;
  a.working_set_bricks = 10;
  a.total_ms = 1.5;
  b.samples = 4;
  b.working_set_bricks = 7;
  b.total_ms = 2;
  a.accumulate(b);
  EXPECT_EQ(a.samples, 7u);
  EXPECT_EQ(a.working_set_bricks, 10u);
  EXPECT_DOUBLE_EQ(a.total_ms, 3.5);
}
