// The Vulkan renderer against the rendering model: a naive level-0 raycaster written in the test
// is the oracle. Validation layers are on; any message fails the pass (it throws).
#include <gtest/gtest.h>

#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

RendererConfig vcfg(int brick = 32) {
  RendererConfig c;
  c.brick = brick;
  c.validation = true;
  c.pool_mb = 16;
  c.threads = 2;
  return c;
}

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
  return std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1.25}, blobs, ranges);
}

TEST(VulkanRenderer, FullResMatchesModel) {
  auto src = source();
  auto r = make_vulkan_renderer(src, vcfg());
  for (bool shading : {false, true})
    for (const Camera& cam : {persp(), ortho()}) {
      FrameParams p = small(shading, true);
      Converged c = run_frame(*r, cam, test_tf(), p);
      ASSERT_TRUE(c.converged);
      ImageRGBA ref = naive_render(*src, cam, test_tf(), p);
      double db = psnr_rgb8(c.last, ref);
      EXPECT_GE(db, 40.0) << "shading " << shading << " ortho " << (cam.projection == Projection::Orthographic);
    }
}

}  // namespace
}  // namespace gridleap::test
