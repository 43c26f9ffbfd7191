// The Vulkan renderer's level of detail and the work it skips, against the reference renderer:
// the level each pixel shows is the one rendering model section 12 gives (also for a pyramid
// whose levels are not 2^L apart), adaptive images match the reference's adaptive ones, early
// ray termination and leaping cut the samples the reference takes, and requests are neither
// dropped by the hash table nor by the pager while they have room. tests/mutation/run.py
// shows each of these failing under the fault it guards against.
#include <gtest/gtest.h>

#include "render/level_choice.h"
#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

Camera persp() {
  Camera c;
  c.eye = {1.1, 0.8, 1.5};
  c.up = {0, 1, 0};
  c.fov_y = 40;
  return c;
}

Camera ortho() {
  Camera c;
  c.eye = {-1.5, 0.4, 0.8};
  c.up = {0, 0, 1};
  c.projection = Projection::Orthographic;
  c.height = 1.3;
  return c;
}

FrameParams adaptive(double pixel_error) {
  FrameParams p;
  p.width = 64;
  p.height = 48;
  p.pixel_error = pixel_error;
  p.max_passes = 60;
  return p;
}

// Compares the two renderers' lod debug views on the pixels the volume covers (the reference's
// image has A >= 0.01 there): the fraction where both show a level and the mean levels they
// encode (green = 1 - level / (levels - 1)) are within 0.05 of a level (the means weigh each
// sample by what it adds to A; the atlas's filtering moves values by its 1/256-texel grid).
double lod_views_agree(const ImageRGBA& v, const ImageRGBA& ref, const ImageRGBA& ref_image, int levels,
                       size_t* covered) {
  size_t n = 0, same = 0;
  const double span = std::max(1, levels - 1);
  for (size_t i = 0; i < size_t(v.width) * size_t(v.height); ++i) {
    if (ref_image.rgba[4 * i + 3] < 0.01f) continue;
    const float* a = &v.rgba[4 * i];
    const float* b = &ref.rgba[4 * i];
    ++n;
    same += a[3] == 1.0f && b[3] == 1.0f && std::abs(double(a[1]) - double(b[1])) * span <= 0.05;
  }
  *covered = n;
  return n ? double(same) / double(n) : 0.0;
}

// Renders the scene adaptively on both engines: the lod views agree on 99 % of the covered
// pixels, the images hold the adaptive floor, and the frame does use coarse levels.
void check_levels(std::shared_ptr<BrickSource> src, int brick, const Camera& cam, const TransferFunction& tf,
                  double pixel_error, bool shading) {
  auto r = make_vulkan_renderer(src, vcfg(brick));
  FrameParams p = adaptive(pixel_error);
  p.shading = shading;
  Converged img = run_frame(*r, cam, tf, p);
  ASSERT_TRUE(img.converged);
  ReferenceFrame ref = reference_frame(src, cam, tf, p);
  double db = psnr_rgb8_covered(img.last, ref.image);
  p.debug = DebugView::Lod;
  Converged view = run_frame(*r, cam, tf, p);
  ASSERT_TRUE(view.converged);
  ReferenceFrame ref_view = reference_frame(src, cam, tf, p);
  size_t covered = 0;
  double agree = lod_views_agree(view.last, ref_view.image, ref.image, int(src->info().levels.size()), &covered);
  double max_lod = 0;
  for (float l : ref.lod) max_lod = std::max(max_lod, double(l));
  std::printf("%s pixel error %.1f: lod view agrees on %.2f %% of %zu pixels, image %.1f dB, max level %.2f\n",
              cam.projection == Projection::Orthographic ? "ortho" : "persp", pixel_error, 100 * agree, covered, db,
              max_lod);
  EXPECT_GT(covered, size_t(p.width * p.height / 10));
  EXPECT_GE(agree, 0.99);
  EXPECT_GE(db, kAdaptiveFloorDb);
  EXPECT_GT(max_lod, 0.5) << "the scene must sample coarse levels";
}

TEST(VulkanLod, EachPixelShowsTheLevelTheRuleGives) {
  auto src = std::make_shared<MemorySource>(Dims3{64, 56, 48}, std::array<double, 3>{1, 1, 1}, blobs, true, 16);
  for (double pe : {1.0, 3.0}) check_levels(src, 16, persp(), test_tf(), pe, pe > 2);
  check_levels(src, 16, ortho(), test_tf(), 2.5, false);
}

// A pyramid as OME-Zarr images bring (model section 12): voxels (1, 1, 3), levels that halve
// x and y only, so level L's smallest edge is min(2^L, 3) and not 2^L: the rule picks level 2
// where 2^L steps would pick level 1, and level 2's samples are 2 steps apart, not 4.
TEST(VulkanLod, OwnPyramidWhoseLevelsAreNotPowersOfTwoApart) {
  Dims3 d{64, 64, 20};
  std::vector<LevelDesc> levels;
  for (int L = 0; L < 3; ++L) {
    LevelDesc l;
    l.dims = {d[0] >> L, d[1] >> L, d[2]};
    l.halved = {L > 0, L > 0, false};
    l.halvings = {L, L, 0};
    levels.push_back(l);
  }
  auto src = std::make_shared<MemorySource>(d, std::array<double, 3>{1, 1, 3}, blobs, true, 16, levels);
  LevelChoice lc(src->info(), persp(), adaptive(2));
  EXPECT_EQ(lc.stride_log2(1), 1);
  EXPECT_EQ(lc.stride_log2(2), 1) << "delta_2 = 3 delta: 2^1 steps";
  EXPECT_EQ(lc.from(2), 1.5 * lc.from(1)) << "3 delta against 2 delta";
  check_levels(src, 16, persp(), test_tf(), 2.0, false);
}

// A volume with nothing empty (every value visible): no leap is possible, so a warm frame takes
// exactly the reference's samples; early ray termination is what keeps the count down (the
// TF is nearly opaque: most rays stop after a few samples).
TEST(VulkanWork, WithNothingToLeapAWarmFrameTakesTheReferencesSamples) {
  auto src = std::make_shared<MemorySource>(Dims3{48, 40, 32}, std::array<double, 3>{1, 1, 1},
                                            [](double x, double y, double z) { return 0.3 + 0.5 * blobs(x, y, z); },
                                            true, 16);
  TransferFunction tf;
  tf.colors = {{0.0, 0.2, 0.4, 0.9}, {1.0, 1.0, 0.9, 0.6}};
  tf.opacity = {{0.0, 0.2}, {1.0, 0.6}};
  auto r = make_vulkan_renderer(src, vcfg(16));
  for (bool full_res : {true, false}) {
    FrameParams p = adaptive(2);
    p.full_res = full_res;
    ASSERT_TRUE(run_frame(*r, persp(), tf, p).converged);
    Converged warm = run_frame(*r, persp(), tf, p);
    ASSERT_TRUE(warm.converged);
    EXPECT_EQ(warm.passes, 1);
    ReferenceFrame ref = reference_frame(src, persp(), tf, p);
    std::printf("full res %d: %llu samples, reference %llu\n", int(full_res), (unsigned long long)warm.total.samples,
                (unsigned long long)ref.samples);
    EXPECT_NEAR(double(warm.total.samples), double(ref.samples), 1e-3 * double(ref.samples));
    EXPECT_GE(psnr_rgb8_covered(warm.last, ref.image), full_res ? full_res_floor_db() : kAdaptiveFloorDb);
  }
}

// Where much of the box is empty under the TF, the warm frame takes under 60 % of the
// reference's samples (which samples every place): empty bricks and cells are leapt (47 %
// today; 93 % with the cells' leaps switched off, bricks alone).
TEST(VulkanWork, LeapingSkipsMostOfTheReferencesSamples) {
  auto src = std::make_shared<MemorySource>(Dims3{64, 56, 48}, std::array<double, 3>{1, 1, 1}, blobs, true, 16);
  auto r = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = adaptive(1);
  p.full_res = true;
  ASSERT_TRUE(run_frame(*r, persp(), test_tf(), p).converged);
  Converged warm = run_frame(*r, persp(), test_tf(), p);
  ASSERT_TRUE(warm.converged);
  ReferenceFrame ref = reference_frame(src, persp(), test_tf(), p);
  double part = double(warm.total.samples) / double(ref.samples);
  std::printf("leaping: %llu samples of the reference's %llu (%.3f)\n", (unsigned long long)warm.total.samples,
              (unsigned long long)ref.samples, part);
  EXPECT_GT(warm.total.samples, 0u);
  EXPECT_LT(part, 0.6);
}

// A cold frame with room in the hash table (a few hundred distinct bricks in 4096 entries)
// drops no request, and with room in the pool every brick a pass asks for is loaded in the
// next one (the TF makes every brick visible, so none is found empty on arrival).
TEST(VulkanWork, EveryRequestIsKeptAndLoadedTheNextPass) {
  auto src = std::make_shared<MemorySource>(Dims3{120, 90, 72}, std::array<double, 3>{1, 1, 1}, blobs, false, 16);
  TransferFunction tf;
  tf.colors = {{0.0, 0.3, 0.3, 0.3}, {1.0, 1.0, 1.0, 1.0}};
  tf.opacity = {{0.0, 0.002}, {1.0, 0.3}};
  RendererConfig cfg = vcfg(16);
  cfg.pool_mb = 64;
  auto r = make_vulkan_renderer(src, cfg);
  FrameParams p = adaptive(1);
  p.full_res = true;
  r->begin_frame(persp(), tf, p);
  uint64_t asked = 0, requested_total = 0;
  bool converged = false;
  for (int i = 0; i < p.max_passes && !converged; ++i) {
    PassStats ps;
    converged = r->pass(&ps);
    EXPECT_EQ(ps.requests_dropped, 0u) << "pass " << i;
    if (i > 0) EXPECT_EQ(ps.bricks_loaded, asked) << "pass " << i << " loads what pass " << i - 1 << " asked for";
    asked = ps.bricks_requested;
    requested_total += asked;
  }
  EXPECT_TRUE(converged);
  EXPECT_GT(requested_total, 200u) << "enough requests that a weak table would drop some";
}

}  // namespace
}  // namespace gridleap::test
