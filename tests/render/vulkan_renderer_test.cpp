// The Vulkan renderer against the rendering model: a naive level-0 raycaster written in the test
// is the oracle. Validation layers are on; any message fails the pass (it throws).
#include <gtest/gtest.h>

#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

Camera persp() {
  Camera c;
  c.eye = {1.2, 0.9, 1.6};
  c.target = {0, 0, 0};
  c.up = {0, 1, 0};
  c.fov_y = 35;
  return c;
}

Camera ortho() {
  Camera c;
  c.eye = {-1.5, 0.4, 0.8};
  c.target = {0, 0, 0};
  c.up = {0, 0, 1};
  c.projection = Projection::Orthographic;
  c.height = 1.3;
  return c;
}

FrameParams small(bool shading, bool full_res) {
  FrameParams p;
  p.width = 64;
  p.height = 48;
  p.shading = shading;
  p.full_res = full_res;
  p.max_passes = 50;
  return p;
}

std::shared_ptr<MemorySource> source(bool ranges = true) {
  return std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1.25}, blobs, ranges, 16);
}

TEST(VulkanRenderer, FullResMatchesModel) {
  auto src = source();
  auto r = make_vulkan_renderer(src, vcfg());
  for (bool shading : {false, true})
    for (const Camera& cam : {persp(), ortho()}) {
      FrameParams p = small(shading, true);
      Converged c = run_frame(*r, cam, test_tf(), p);
      ASSERT_TRUE(c.converged);
      ImageRGBA ref = reference_render(src, cam, test_tf(), p);
      EXPECT_GE(psnr_rgb8_covered(naive_render(*src, cam, test_tf(), p), ref), 50.0) << "the two oracles agree";
      size_t covered = 0;
      double db = psnr_rgb8_covered(c.last, ref, &covered);
      std::printf("full resolution, shading %d, %s: %.1f dB over %zu covered pixels\n", int(shading),
                  cam.projection == Projection::Orthographic ? "ortho" : "persp", db, covered);
      EXPECT_GT(covered, size_t(p.width * p.height / 10));
      EXPECT_GE(db, full_res_floor_db()) << "shading " << shading << " ortho " << (cam.projection == Projection::Orthographic);
    }
}

TEST(VulkanRenderer, AdaptiveMatchesTheReferencesAdaptiveFrameAndUsesCoarseLevels) {
  auto src = source(false);
  auto r = make_vulkan_renderer(src, vcfg(16));
  for (const Camera& cam : {persp(), ortho()}) {
    FrameParams p = small(true, false);
    p.pixel_error = 3;
    Converged c = run_frame(*r, cam, test_tf(), p);
    ASSERT_TRUE(c.converged);
    double db = psnr_rgb8_covered(c.last, reference_frame(src, cam, test_tf(), p).image);
    std::printf("adaptive, pixel error 3, %s: %.1f dB\n", cam.projection == Projection::Orthographic ? "ortho" : "persp", db);
    EXPECT_GE(db, kAdaptiveFloorDb);
    double max_lod = 0;
    for (float l : r->lod_layer()) max_lod = std::max(max_lod, double(l));
    EXPECT_GT(max_lod, 0.5) << "an adaptive frame this coarse samples levels above 0";
  }
}

TEST(VulkanRenderer, SameImageWhateverBricksStrategyPoolAndHash) {
  auto src = std::make_shared<MemorySource>(Dims3{120, 90, 72}, std::array<double, 3>{1, 1, 1}, blobs, false, 32);
  Camera cam = persp();
  FrameParams p = small(true, true);
  p.max_passes = 200;
  ImageRGBA ref = reference_render(src, cam, test_tf(), p);
  struct Case {
    int brick;
    Strategy strategy;
    uint64_t pool_mb;
    uint32_t hash;
  };
  std::vector<ImageRGBA> images;
  for (Case k : {Case{16, Strategy::Greedy, 16, 4096}, Case{32, Strategy::Greedy, 16, 4096},
                 Case{64, Strategy::Greedy, 16, 4096}, Case{32, Strategy::Global, 16, 4096},
                 Case{32, Strategy::Greedy, 1, 4096}, Case{16, Strategy::Global, 16, 8}}) {
    RendererConfig cfg = vcfg(k.brick);
    cfg.pool_mb = k.pool_mb;
    cfg.hash_size = k.hash;
    auto r = make_vulkan_renderer(src, cfg);
    FrameParams q = p;
    q.strategy = k.strategy;
    Converged c = run_frame(*r, cam, test_tf(), q);
    SCOPED_TRACE("brick " + std::to_string(k.brick) + " pool " + std::to_string(k.pool_mb) + " hash " +
                 std::to_string(k.hash));
    ASSERT_TRUE(c.converged) << c.passes << " passes";
    EXPECT_GE(psnr_rgb8_covered(c.last, ref), full_res_floor_db());
    if (!images.empty()) EXPECT_GE(psnr_rgb8_covered(c.last, images[0]), full_res_floor_db());
    if (k.pool_mb == 1) {
      EXPECT_GT(c.total.bricks_evicted, 0u) << "the pool must be smaller than the working set";
      // The pool takes the loaded bricks most wanted first, whatever order the loaders finished
      // in: 9 passes here, where taking them as they came made it anything from 13 to over 200.
      EXPECT_LE(c.passes, 30);
    }
    if (k.hash == 8) EXPECT_GT(c.total.requests_dropped, 0u) << "a tiny table drops requests";
    images.push_back(c.last);
  }
}

TEST(VulkanRenderer, ColdStartFirstPassIsWhole) {
  auto src = source(false);
  auto r = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = small(false, true);
  Converged c = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(c.converged);
  EXPECT_GT(c.passes, 1);
  // Every ray the converged image needs was traced through the whole box in the first pass
  // (from coarse data where fine data were missing): none is left unrendered.
  size_t covered = 0, first_opaque = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x)
      if (c.last.px(x, y)[3] > 0.02f) {
        ++covered;
        EXPECT_NE(c.first_class[size_t(y) * p.width + x], 0.0f) << "pixel " << x << "," << y;
        if (c.first.px(x, y)[3] > 0.0f) ++first_opaque;
      }
  EXPECT_GT(covered, size_t(p.width * p.height / 10));
  EXPECT_GT(first_opaque, covered * 8 / 10);
  EXPECT_GE(psnr_rgb8(c.first, c.last), 15.0);
}

// A preview pass is a whole picture at 1/4 of the size, each of its pixels standing for a
// 4x4 block, and costs about a sixteenth of the rays; the frame still converges to the right
// image, and a warm frame too renders its preview first.
TEST(VulkanRenderer, PreviewPassIsAWholeQuarterSizePicture) {
  auto src = source(false);
  auto r = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = small(false, true);
  p.preview = 4;
  Converged c = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(c.converged);
  EXPECT_GE(c.passes, 2);
  FrameParams full = p;
  full.preview = 0;
  ImageRGBA ref = reference_render(src, persp(), test_tf(), full);
  EXPECT_GE(psnr_rgb8_covered(c.last, ref), full_res_floor_db());
  size_t covered = 0, first_opaque = 0;
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      // Constant over each block of the preview raster.
      int bx = x / 4 * 4, by = y / 4 * 4;
      for (int ch = 0; ch < 4; ++ch) ASSERT_EQ(c.first.px(x, y)[ch], c.first.px(bx, by)[ch]) << x << "," << y;
      if (ref.px(x, y)[3] > 0.3f) {
        ++covered;
        if (c.first.px(x, y)[3] > 0.0f) ++first_opaque;
      }
    }
  EXPECT_GT(first_opaque, covered * 7 / 10) << "the preview shows the volume where the frame does";
  EXPECT_GE(psnr_rgb8(c.first, c.last), 12.0);
  Converged warm = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(warm.converged);
  EXPECT_EQ(warm.passes, 2) << "a warm frame: its preview, then one full pass";
  EXPECT_GE(psnr_rgb8_covered(warm.last, ref), full_res_floor_db());
  FrameParams bad = p;
  bad.preview = 65;
  EXPECT_THROW(r->begin_frame(persp(), test_tf(), bad), UsageError);
}

TEST(VulkanRenderer, NoSeamsAcrossManyBrickBoundaries) {
  auto src = source(true);
  auto r = make_vulkan_renderer(src, vcfg(16));
  // Axis-aligned orthographic rays run along brick faces; the diagonal one crosses many.
  Camera along;
  along.eye = {0, 0, 2};
  along.up = {0, 1, 0};
  along.projection = Projection::Orthographic;
  along.height = 0.9;
  Camera diag;
  diag.eye = {1.4, 1.3, 1.2};
  diag.fov_y = 28;
  for (const Camera& cam : {along, diag})
    for (bool shading : {false, true}) {
      FrameParams p = small(shading, true);
      p.width = 96;
      p.height = 72;
      Converged c = run_frame(*r, cam, test_tf(), p);
      ASSERT_TRUE(c.converged);
      EXPECT_GE(psnr_rgb8_covered(c.last, reference_render(src, cam, test_tf(), p)), full_res_floor_db());
    }
}

// A configuration the renderer cannot take is a UsageError naming the option, thrown before the
// renderer makes anything of its own (the pool's layout is resolved before its pipeline compiles).
TEST(VulkanRenderer, BadConfigurationIsAUsageErrorNamingTheOption) {
  auto src = source();
  auto expect_usage = [&](RendererConfig c, const std::string& want) {
    try {
      make_vulkan_renderer(src, c);
      ADD_FAILURE() << "no error, want one naming " << want;
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  RendererConfig c = vcfg();
  c.brick = 24;
  expect_usage(c, "--brick 24");
  c = vcfg();
  c.pool_mb = 0;
  expect_usage(c, "--pool-mb");
  // A terabyte of 2x2-corner records is beyond any device's texel buffer.
  c = vcfg();
  c.pool_layout = PoolLayout::TexelBuffer;
  c.pool_mb = 1 << 20;
  expect_usage(c, "pool_layout buffer: pool_mb 1048576 exceeds the device's texel buffer limit");
  // The renderer works after them: nothing was left half made.
  Converged ok = run_frame(*make_vulkan_renderer(src, vcfg()), persp(), test_tf(), small(false, false));
  EXPECT_TRUE(ok.converged);
}

}  // namespace
}  // namespace gridleap::test
