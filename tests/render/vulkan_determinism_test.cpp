// A converged frame is a function of its inputs (source, scene, parameters): the same bytes from
// a cold renderer, from a warm one after other cameras, TFs and sizes, from pools of very
// different sizes (so other slots, evictions and more passes), with each pool layout.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include <cstring>

#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

Camera cam_a() {
  Camera c;
  c.eye = {1.25, 0.8, 1.55};
  c.fov_y = 35;
  return c;
}

Camera cam_b() {
  Camera c;
  c.eye = {-1.4, 0.3, -1.1};
  c.fov_y = 50;
  return c;
}

Camera cam_ortho() {
  Camera c;
  c.eye = {0.2, -1.6, 0.9};
  c.up = {0, 0, 1};
  c.projection = Projection::Orthographic;
  c.height = 1.2;
  return c;
}

TransferFunction tf_other() {
  TransferFunction tf;
  tf.colors = {{0.0, 1.0, 0.2, 0.1}, {1.0, 0.2, 0.4, 1.0}};
  tf.opacity = {{0.0, 0.0}, {0.4, 0.0}, {0.7, 0.2}, {1.0, 0.9}};
  return tf;
}

// Adaptive (coarse levels in the distance) and shaded: every part of the march takes part.
FrameParams scene_params(int w = 96, int h = 72) {
  FrameParams p;
  p.width = w;
  p.height = h;
  p.shading = true;
  p.pixel_error = 1.5;
  p.max_passes = 400;
  return p;
}

std::shared_ptr<MemorySource> volume() {
  return std::make_shared<MemorySource>(Dims3{112, 96, 80}, std::array<double, 3>{1, 1, 1.2}, blobs, true, 16);
}

size_t differing_floats(const ImageRGBA& a, const ImageRGBA& b) {
  if (a.rgba.size() != b.rgba.size()) return SIZE_MAX;
  size_t n = 0;
  for (size_t i = 0; i < a.rgba.size(); ++i)
    if (std::memcmp(&a.rgba[i], &b.rgba[i], sizeof(float)) != 0) ++n;
  return n;
}

ImageRGBA converged(FrameRenderer& r, const Camera& cam, const TransferFunction& tf, const FrameParams& p) {
  Converged c = run_frame(r, cam, tf, p);
  EXPECT_TRUE(c.converged) << c.passes << " passes";
  return c.last;
}

// A source whose bricks take a while to read (a remote store's latency): the pager's loads then
// finish during later passes, which raycast with what is resident meanwhile.
class SlowSource : public BrickSource {
 public:
  SlowSource(std::shared_ptr<BrickSource> s, std::chrono::milliseconds delay) : s_(std::move(s)), delay_(delay) {}
  const SourceInfo& info() const override { return s_->info(); }
  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override {
    std::this_thread::sleep_for(delay_);
    s_->read_brick(level, brick, b, g, out);
  }
  std::optional<std::array<double, 2>> brick_range(int level, const Dims3& brick, int b, int g) override {
    return s_->brick_range(level, brick, b, g);
  }
  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override { s_->read_box(level, lo, hi, out); }

 private:
  std::shared_ptr<BrickSource> s_;
  std::chrono::milliseconds delay_;
};

class Determinism : public ::testing::TestWithParam<PoolLayout> {};

TEST_P(Determinism, ColdWarmAndPoolSizeGiveTheSameBytes) {
  auto src = volume();
  const FrameParams p = scene_params();
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.pool_mb = 64;
  ImageRGBA want;
  {
    // Cold: its own pool (no other renderer holds one of this budget), so everything is missing.
    auto cold = make_vulkan_renderer(src, cfg);
    Converged c = run_frame(*cold, cam_a(), test_tf(), p);
    ASSERT_TRUE(c.converged);
    EXPECT_GE(c.passes, 2) << "the frame must page in over several passes, else this proves little";
    want = c.last;
    // And it must sample coarse levels.
    FrameParams q = p;
    q.debug = DebugView::Lod;
    converged(*cold, cam_a(), test_tf(), q);
    double max_lod = 0;
    for (float l : cold->lod_layer()) max_lod = std::max<double>(max_lod, l);
    EXPECT_GT(max_lod, 0.5) << "the scene must sample coarse levels";
  }

  // Warm: other cameras, TFs, sizes and a preview first, then the same frame.
  auto warm = make_vulkan_renderer(src, cfg);
  converged(*warm, cam_b(), tf_other(), scene_params(64, 64));
  FrameParams full = scene_params(50, 40);
  full.full_res = true;
  converged(*warm, cam_ortho(), test_tf(), full);
  FrameParams pre = scene_params(120, 90);
  pre.preview = 4;
  converged(*warm, cam_a(), tf_other(), pre);
  EXPECT_EQ(differing_floats(converged(*warm, cam_a(), test_tf(), p), want), 0u) << "warm renderer";
  // And again, now that everything it needs is resident (one pass).
  EXPECT_EQ(differing_floats(converged(*warm, cam_a(), test_tf(), p), want), 0u) << "second warm frame";

  // A pool far smaller than the working set (evictions, many passes) and a large one.
  for (uint64_t mb : {2ull, 512ull}) {
    RendererConfig c2 = cfg;
    c2.pool_mb = mb;
    if (GetParam() == PoolLayout::TexelBuffer && mb == 512) c2.pool_mb = 128;  // lavapipe's texel limit
    auto r = make_vulkan_renderer(src, c2);
    EXPECT_EQ(differing_floats(converged(*r, cam_a(), test_tf(), p), want), 0u) << "pool " << c2.pool_mb << " MiB";
  }
}

// The asynchronous pager: passes that never wait for their bricks (page_wait_ms 0) on a source
// whose reads are slow converge to the bytes of passes that wait for every brick (-1), through
// more passes, some of which found nothing new.
TEST_P(Determinism, PassesThatDoNotWaitForTheirBricksConvergeToTheSameBytes) {
  auto src = volume();
  const FrameParams p = scene_params();
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.pool_mb = 64;
  Converged waited = run_frame(*make_vulkan_renderer(src, cfg), cam_a(), test_tf(), p);
  ASSERT_TRUE(waited.converged);
  for (int wait_ms : {0, 5}) {
    SCOPED_TRACE("page_wait_ms " + std::to_string(wait_ms));
    RendererConfig c2 = cfg;
    c2.page_wait_ms = wait_ms;
    c2.pool_mb = 64 + 1 + uint64_t(wait_ms);  // a pool of its own: cold
    auto slow = std::make_shared<SlowSource>(src, std::chrono::milliseconds(4));
    auto r = make_vulkan_renderer(slow, c2);
    Converged c = run_frame(*r, cam_a(), test_tf(), p);
    ASSERT_TRUE(c.converged) << c.passes << " passes";
    EXPECT_EQ(differing_floats(c.last, waited.last), 0u);
    EXPECT_GT(c.passes, waited.passes) << "the passes should have run ahead of the loads";
    EXPECT_GT(c.total.load_ms, 0.0);
  }
}

// Frames of which only the converged one is used (render, batch): unfinished rays stop once the
// pass can take no more of their requests. A small table makes that happen in every pass; the
// frame converges to the same bytes through fewer samples, and a frame cut to one pass by
// max_passes keeps that pass's complete image.
TEST_P(Determinism, FinalOnlyPassesConvergeToTheSameBytesThroughFewerSamples) {
  auto src = volume();
  FrameParams p = scene_params();
  p.full_res = true;  // level 0: many more missing bricks than the table holds
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.hash_size = 8;
  uint64_t own_pool = 66;  // each renderer a pool of its own: cold
  auto cold = [&] {
    cfg.pool_mb = own_pool++;
    return make_vulkan_renderer(src, cfg);
  };
  // Held to the end: the device context, and with it the compiled pipelines, lives while a
  // renderer does.
  auto first = cold();
  Converged shown = run_frame(*first, cam_a(), test_tf(), p);
  ASSERT_TRUE(shown.converged) << shown.passes << " passes";
  ASSERT_GE(shown.passes, 3) << "the frame must page in over several passes, else this proves little";
  FrameParams f = p;
  f.progressive = false;
  cfg.final_only_frames = true;
  Converged final_only = run_frame(*cold(), cam_a(), test_tf(), f);
  ASSERT_TRUE(final_only.converged) << final_only.passes << " passes";
  EXPECT_EQ(differing_floats(final_only.last, shown.last), 0u);

  // The first pass of a cold frame (everything but the coarsest level missing) in both ways,
  // each followed by the same complete pass (the last that max_passes allows): the first
  // final-only pass takes far fewer samples. Until its pipeline variants have compiled (in the
  // background; these renderers compile the usual final-only ones ahead, but not the shaded
  // ones of this scene) a final-only pass runs the usual ones, hence a few tries.
  FrameParams two = p, two_final = f;
  two.max_passes = two_final.max_passes = 2;
  Converged a = run_frame(*cold(), cam_a(), test_tf(), two), b;
  for (int attempt = 0; attempt < 20; ++attempt) {
    b = run_frame(*cold(), cam_a(), test_tf(), two_final);
    if (double(b.total.samples) < 0.8 * double(a.total.samples)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  EXPECT_LT(double(b.total.samples), 0.8 * double(a.total.samples))
      << "rays that could ask for nothing more should have stopped";

  FrameParams one = p, one_final = f;
  one.max_passes = one_final.max_passes = 1;
  Converged c1 = run_frame(*cold(), cam_a(), test_tf(), one);
  Converged f1 = run_frame(*cold(), cam_a(), test_tf(), one_final);
  ASSERT_FALSE(c1.converged);
  EXPECT_EQ(differing_floats(f1.last, c1.last), 0u) << "the last pass allowed completes its rays";
}

// Four renderers on one pool (the process shares it: same device, format, brick and budget),
// their passes interleaved as the server's render thread does, on other cameras and TFs; the
// pool is small, so they evict each other's bricks.
TEST_P(Determinism, SharingThePoolWithThreeOthersGivesTheSameBytes) {
  auto src = volume();
  const FrameParams p = scene_params();
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.pool_mb = 64;
  ImageRGBA want = converged(*make_vulkan_renderer(src, cfg), cam_a(), test_tf(), p);

  for (uint64_t mb : {uint64_t(3), uint64_t(64)}) {
    SCOPED_TRACE("pool " + std::to_string(mb) + " MiB");
    cfg.pool_mb = mb;
    std::vector<std::unique_ptr<FrameRenderer>> r;
    for (int k = 0; k < 4; ++k) r.push_back(make_vulkan_renderer(src, cfg));
    r[1]->begin_frame(cam_b(), tf_other(), scene_params(64, 64));
    r[2]->begin_frame(cam_ortho(), test_tf(), scene_params(80, 60));
    r[3]->begin_frame(cam_a(), tf_other(), scene_params(48, 48));
    r[0]->begin_frame(cam_a(), test_tf(), p);
    std::vector<bool> done(4, false);
    for (int round = 0; round < p.max_passes && !(done[0] && done[1] && done[2] && done[3]); ++round)
      for (int k = 0; k < 4; ++k)
        if (!done[k]) done[k] = r[k]->pass(nullptr);
    ASSERT_TRUE(done[0]);
    EXPECT_EQ(differing_floats(r[0]->image(), want), 0u);
    // A fifth renderer on the same dataset finds the bricks the others loaded.
    auto late = make_vulkan_renderer(src, cfg);
    Converged c = run_frame(*late, cam_a(), test_tf(), p);
    EXPECT_EQ(differing_floats(c.last, want), 0u);
    if (mb == 64) EXPECT_EQ(c.total.bricks_loaded, 0u) << "everything it needs is in the shared pool";
  }
}

// The server's scheduler pauses a long pass between its pieces to serve another session, whose
// passes evict the paused one's bricks (a small pool); taken up again, the frame converges to
// the same bytes. The same frame without its layers (as a stream renders it) has the same
// colour, and rgb8() reads it as to_rgb8 does. A pass stopped part-way leaves the next frame whole.
TEST_P(Determinism, PassesPausedBetweenTheirPiecesConvergeToTheSameBytes) {
  auto src = volume();
  FrameParams p = scene_params(256, 192);  // enough tiles and unfinished rays to be cut in pieces
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.pool_mb = 64;
  ImageRGBA want = converged(*make_vulkan_renderer(src, cfg), cam_a(), test_tf(), p);
  cfg.pool_mb = GetParam() == PoolLayout::TexelBuffer ? 8 : 2;  // the buffer's slots are 4x larger
  // Two other sessions render other datasets at full resolution in turn, so that their loads
  // during this one's pauses evict slots.
  auto y = std::make_shared<MemorySource>(
      Dims3{72, 88, 64}, std::array<double, 3>{1, 1, 1},
      [](double a, double b, double c) { return blobs(1 - b, a, c); }, true, 16);
  auto z = std::make_shared<MemorySource>(
      Dims3{80, 64, 72}, std::array<double, 3>{1, 1, 1},
      [](double a, double b, double c) { return blobs(c, 1 - a, b); }, true, 16);
  auto r = make_vulkan_renderer(src, cfg);
  std::unique_ptr<FrameRenderer> others[] = {make_vulkan_renderer(y, cfg), make_vulkan_renderer(z, cfg)};
  p.layers = false;
  r->set_control([] { return PassControl::Yield; });
  r->begin_frame(cam_a(), test_tf(), p);
  FrameParams po = scene_params(128, 96);
  po.full_res = true;
  int yields = 0, whole = 0, turn = 0, evicted = 0;
  others[0]->begin_frame(cam_b(), tf_other(), po);
  bool done = false;
  for (int i = 0; i < 16 * p.max_passes && !done; ++i) {
    PassStats ps, pk;
    done = r->pass(&ps);
    (ps.yielded ? yields : whole)++;
    if (others[turn % 2]->pass(&pk)) {
      ++turn;
      others[turn % 2]->begin_frame(turn % 4 < 2 ? cam_b() : cam_ortho(), tf_other(), po);
    }
    evicted += int(pk.bricks_evicted + ps.bricks_evicted);
  }
  ASSERT_TRUE(done);
  EXPECT_GT(yields, 4 * whole) << "most calls should have run one piece and paused";
  EXPECT_GT(evicted, 0) << "the renderers must evict each other's bricks";
  EXPECT_EQ(differing_floats(r->image(), want), 0u);
  const float bg[3] = {0.2f, 0.3f, 0.4f};
  EXPECT_EQ(r->rgb8(bg), to_rgb8(r->image(), bg));

  // Stopped at the first piece boundary: cancelled, and the frame begun after it is whole.
  r->set_control([] { return PassControl::Stop; });
  r->begin_frame(cam_b(), test_tf(), p);
  PassStats ps;
  EXPECT_FALSE(r->pass(&ps));
  EXPECT_TRUE(ps.cancelled);
  r->set_control({});
  p.layers = true;
  EXPECT_EQ(differing_floats(converged(*r, cam_a(), test_tf(), p), want), 0u);
}

// Two datasets in one pool: each renderer sees only its own source's bricks, and a small pool
// makes them evict each other's.
TEST_P(Determinism, TwoDatasetsInOnePoolKeepTheirOwnBricks) {
  auto x = volume();
  auto y = std::make_shared<MemorySource>(
      Dims3{72, 88, 64}, std::array<double, 3>{1, 1, 1},
      [](double a, double b, double c) { return blobs(1 - b, a, c); }, true, 16);
  const FrameParams p = scene_params(80, 60);
  RendererConfig cfg = vcfg(16);
  cfg.pool_layout = GetParam();
  cfg.pool_mb = 41;
  ImageRGBA want_x = converged(*make_vulkan_renderer(x, cfg), cam_a(), test_tf(), p);
  ImageRGBA want_y = converged(*make_vulkan_renderer(y, cfg), cam_b(), test_tf(), p);
  cfg.pool_mb = 3;
  auto rx = make_vulkan_renderer(x, cfg), ry = make_vulkan_renderer(y, cfg);
  rx->begin_frame(cam_a(), test_tf(), p);
  ry->begin_frame(cam_b(), test_tf(), p);
  bool dx = false, dy = false;
  for (int i = 0; i < p.max_passes && !(dx && dy); ++i) {
    if (!dx) dx = rx->pass(nullptr);
    if (!dy) dy = ry->pass(nullptr);
  }
  ASSERT_TRUE(dx && dy);
  EXPECT_EQ(differing_floats(rx->image(), want_x), 0u);
  EXPECT_EQ(differing_floats(ry->image(), want_y), 0u);
}

INSTANTIATE_TEST_SUITE_P(Layouts, Determinism, ::testing::Values(PoolLayout::TexelBuffer, PoolLayout::Atlas),
                         [](const auto& info) { return std::string(pool_layout_name(info.param)); });

}  // namespace
}  // namespace gridleap::test
