// Frame-level behaviour of the Vulkan renderer: TF changes reclassify in the background without
// blocking passes, debug views and layers, pass statistics (samples counted independently).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

Camera persp() {
  Camera c;
  c.eye = {1.3, 0.7, 1.5};
  c.fov_y = 35;
  return c;
}

FrameParams small() {
  FrameParams p;
  p.width = 64;
  p.height = 48;
  p.full_res = true;
  p.max_passes = 60;
  return p;
}

// Delegates to a source; while closed, brick_range calls from any thread but the test's wait.
class GatedSource : public BrickSource {
 public:
  explicit GatedSource(std::shared_ptr<BrickSource> s) : s_(std::move(s)), owner_(std::this_thread::get_id()) {}
  const SourceInfo& info() const override { return s_->info(); }
  void read_brick(int l, const Dims3& b, int e, int g, void* out) override { s_->read_brick(l, b, e, g, out); }
  void read_box(int l, const Dims3& lo, const Dims3& hi, void* out) override { s_->read_box(l, lo, hi, out); }
  std::optional<std::array<double, 2>> brick_range(int l, const Dims3& b, int e, int g) override {
    if (std::this_thread::get_id() != owner_) {
      std::unique_lock<std::mutex> lk(mu_);
      ++background_calls_;
      if (closed_) {
        ++waiting_;
        cv_.wait(lk, [&] { return !closed_; });
        --waiting_;
      }
    }
    return s_->brick_range(l, b, e, g);
  }
  void close() {
    std::lock_guard<std::mutex> lk(mu_);
    closed_ = true;
  }
  void open() {
    {
      std::lock_guard<std::mutex> lk(mu_);
      closed_ = false;
    }
    cv_.notify_all();
  }
  int waiting() {
    std::lock_guard<std::mutex> lk(mu_);
    return waiting_;
  }
  int64_t background_calls() {
    std::lock_guard<std::mutex> lk(mu_);
    return background_calls_;
  }

 private:
  std::shared_ptr<BrickSource> s_;
  std::thread::id owner_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool closed_ = false;
  int waiting_ = 0;
  int64_t background_calls_ = 0;
};

int64_t total_bricks(const SourceInfo& info, int b) {
  int64_t n = 0;
  for (const auto& l : info.levels) n += brick_count(l.dims, b);
  return n;
}

TEST(VulkanFrame, TfChangeReclassifiesWithoutBlocking) {
  auto mem = std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1}, blobs, true, 16);
  auto src = std::make_shared<GatedSource>(mem);
  RendererConfig cfg = vcfg(16);
  cfg.classify_wait_ms = RendererConfig{}.classify_wait_ms;  // bounded, as served: what is tested here
  auto r = make_vulkan_renderer(src, cfg);
  TransferFunction a = test_tf();
  TransferFunction b = a;
  b.opacity = {{0.0, 0.0}, {0.55, 0.0}, {0.7, 0.4}, {1.0, 0.8}};  // far fewer non-empty bricks
  b.colors = {{0.0, 1.0, 0.3, 0.1}, {1.0, 0.2, 1.0, 0.4}};
  FrameParams p = small();
  Converged c0 = run_frame(*r, persp(), a, p);
  ASSERT_TRUE(c0.converged);
  // Let the first background classification finish before closing the gate.
  int64_t total = total_bricks(src->info(), 16);
  for (int i = 0; i < 2000 && src->background_calls() < total; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(src->background_calls(), total);

  src->close();
  std::atomic<bool> done{false};
  std::thread watchdog([&] {  // a blocked renderer must fail the test, not hang it
    for (int i = 0; i < 1200 && !done; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    src->open();
  });
  Converged c1 = run_frame(*r, persp(), b, p);
  bool classifier_blocked = src->waiting() > 0;
  done = true;
  src->open();
  watchdog.join();
  ASSERT_TRUE(c1.converged);
  EXPECT_TRUE(classifier_blocked) << "the passes ran while the background classification was held";
  EXPECT_GE(psnr_rgb8(c1.last, naive_render(*mem, persp(), b, p)), 40.0);

  Converged c2 = run_frame(*r, persp(), a, p);
  ASSERT_TRUE(c2.converged);
  EXPECT_GE(psnr_rgb8(c2.last, naive_render(*mem, persp(), a, p)), 40.0);
}

TEST(VulkanFrame, DebugViewsAndLayers) {
  auto src = std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1}, blobs, true, 16);
  auto r = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = small();
  Converged c = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(c.converged);
  const auto& depth = r->depth_layer();
  const auto& cls = r->class_layer();
  ASSERT_EQ(depth.size(), size_t(p.width * p.height));
  int seen[4] = {0, 0, 0, 0};
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      size_t i = size_t(y) * p.width + x;
      float A = c.last.px(x, y)[3];
      if (A >= 0.5f) {
        EXPECT_TRUE(std::isfinite(depth[i]) && depth[i] > 0) << x << "," << y;
      } else {
        EXPECT_TRUE(std::isinf(depth[i])) << x << "," << y;
      }
      int k = int(cls[i]);
      ASSERT_GE(k, 0);
      ASSERT_LE(k, 3);
      ++seen[k];
    }
  EXPECT_GT(seen[1] + seen[3], 0);

  p.debug = DebugView::Classification;
  Converged d = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(d.converged);
  const float want[4][4] = {{0, 0, 0, 0}, {0, 1, 0, 1}, {0, 0, 1, 1}, {1, 0, 0, 1}};
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      int k = int(r->class_layer()[size_t(y) * p.width + x]);
      for (int q = 0; q < 4; ++q) ASSERT_EQ(d.last.px(x, y)[q], want[k][q]) << x << "," << y;
    }

  p.debug = DebugView::Lod;
  p.full_res = false;
  p.pixel_error = 4;
  Converged l = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(l.converged);
  int coloured = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x)
      if (l.last.px(x, y)[3] == 1.0f) ++coloured;
  EXPECT_GT(coloured, p.width * p.height / 10);
}

// The rays' tile ranges (render/ray_bounds.h) and the tiles run without a march skip only what
// rays would have leapt: images and layers equal those of a renderer with neither
// (GRIDLEAP_VK_RAY_BOUNDS=0), cold and warm, perspective and orthographic, shaded or not,
// adaptive or full resolution, and once the variants without a march have compiled.
TEST(VulkanFrame, RayRangesChangeNothing) {
  auto src = std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1.25}, blobs, true, 16);
  // Pools of their own (another budget), so that each renderer's first passes page the same.
  RendererConfig other = vcfg(16);
  other.pool_mb += 1;
  ASSERT_EQ(setenv("GRIDLEAP_VK_RAY_BOUNDS", "0", 1), 0);
  auto plain = make_vulkan_renderer(src, vcfg(16));
  ASSERT_EQ(unsetenv("GRIDLEAP_VK_RAY_BOUNDS"), 0);
  auto bounded = make_vulkan_renderer(src, other);
  Camera near = persp(), far = persp(), orth = persp();
  far.eye = {2.6, 1.2, -2.4};
  orth.projection = Projection::Orthographic;
  orth.height = 1.1;
  int frames = 0;
  for (int round = 0; round < 2; ++round) {
    for (const Camera& cam : {near, far, orth})
      for (bool shading : {false, true})
        for (bool full_res : {true, false}) {
          FrameParams p = small();
          p.width = 72;  // not a multiple of the 8-pixel tiles
          p.height = 44;
          p.shading = shading;
          p.full_res = full_res;
          p.pixel_error = 3;
          Converged a = run_frame(*plain, cam, test_tf(), p);
          std::vector<float> a_depth = plain->depth_layer(), a_cls = plain->class_layer();
          Converged b = run_frame(*bounded, cam, test_tf(), p);
          ASSERT_TRUE(a.converged && b.converged);
          ++frames;
          std::string what = "round " + std::to_string(round) + " shading " + std::to_string(shading) + " full_res " +
                             std::to_string(full_res) + " ortho " +
                             std::to_string(cam.projection == Projection::Orthographic);
          EXPECT_EQ(a.first.rgba, b.first.rgba) << what << ": first pass";
          EXPECT_EQ(a.last.rgba, b.last.rgba) << what;
          EXPECT_EQ(a_depth, bounded->depth_layer()) << what;
          EXPECT_EQ(a_cls, bounded->class_layer()) << what;
          EXPECT_EQ(a.total.samples, b.total.samples) << what;
        }
    // The variants without a march compile in the background meanwhile (until then the march
    // runs every tile): the second round runs them.
    std::this_thread::sleep_for(std::chrono::seconds(2));
  }
  EXPECT_EQ(frames, 24);
}

TEST(VulkanFrame, StatsCountSamplesAndBricks) {
  auto src = std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1}, blobs, false, 16);
  auto r = make_vulkan_renderer(src, vcfg(16));
  TransferFunction tf;  // nowhere transparent: no brick is empty, every sample is taken
  tf.colors = {{0, 1, 1, 1}, {1, 1, 1, 1}};
  tf.opacity = {{0, 0.002}, {1, 0.004}};
  FrameParams p = small();
  p.ert = 1.0;
  Converged cold = run_frame(*r, persp(), tf, p);
  ASSERT_TRUE(cold.converged);
  EXPECT_GT(cold.total.bricks_loaded, 0u);
  EXPECT_GE(cold.total.bricks_requested, cold.total.bricks_loaded);

  // Warm: everything is resident, one pass; count the samples of the model independently.
  r->begin_frame(persp(), tf, p);
  PassStats ps;
  ASSERT_TRUE(r->pass(&ps));
  const SourceInfo& info = src->info();
  VolumeGeometry geo = volume_geometry(info.dims, info.spacing);
  CameraFrame fr = camera_frame(persp());
  uint64_t expect = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      Ray ray = camera_ray(persp(), fr, x, y, p.width, p.height);
      double t0 = 0, t1 = 1e300;
      for (int a = 0; a < 3; ++a) {
        double ta = (-geo.half[a] - ray.origin[a]) / ray.dir[a], tb = (geo.half[a] - ray.origin[a]) / ray.dir[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
      }
      double D = p.step * geo.delta;
      if (t1 > t0) expect += uint64_t(std::max(0.0, std::ceil((t1 - t0) / D - 0.5)));
    }
  EXPECT_NEAR(double(ps.samples), double(expect), 0.002 * double(expect));
  EXPECT_EQ(ps.rays_finished, uint64_t(p.width * p.height));
  EXPECT_EQ(ps.bricks_requested, 0u);
  EXPECT_EQ(ps.bricks_loaded, 0u);
  EXPECT_GT(ps.working_set_bricks, 0u);
  EXPECT_EQ(ps.working_set_bytes, ps.working_set_bricks * 20 * 20 * 20);
  EXPECT_GT(ps.raycast_ms, 0.0);
}

TEST(VulkanFrame, BadParametersAreUsageErrors) {
  auto src = std::make_shared<MemorySource>(Dims3{20, 20, 20}, std::array<double, 3>{1, 1, 1}, blobs, false, 16);
  RendererConfig c = vcfg(24);
  EXPECT_THROW(make_vulkan_renderer(src, c), UsageError);
  auto r = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = small();
  p.step = 0;
  EXPECT_THROW(r->begin_frame(persp(), test_tf(), p), UsageError);
  p = small();
  p.width = 0;
  EXPECT_THROW(r->begin_frame(persp(), test_tf(), p), UsageError);
  EXPECT_THROW(r->pass(nullptr), UsageError);
}

}  // namespace
}  // namespace gridleap::test
