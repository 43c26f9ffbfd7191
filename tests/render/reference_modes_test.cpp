// The reference renderer's modes on a field whose answer is known by hand: a ramp along x, under
// the grey ramp TF (colour and opacity equal to s). Slices read the ramp back; a MIP along the
// ramp is the value at the far end of what a clip plane keeps; an iso surface sits where the
// ramp crosses the value.
#include <gtest/gtest.h>

#include "render/render_params.h"
#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

std::shared_ptr<MemorySource> ramp() {
  return std::make_shared<MemorySource>(Dims3{64, 16, 16}, std::array<double, 3>{1, 1, 1},
                                        [](double x, double, double) { return x; }, true, 16);
}

FrameParams params(int w, int h, const std::string& js) {
  FrameParams p;
  p.width = w;
  p.height = h;
  p.full_res = true;
  apply_mode_json(nlohmann::json::parse(js), p.modes);
  return p;
}

ImageRGBA render(const FrameParams& p, const Camera& cam) {
  return reference_render(ramp(), cam, default_tf(), p);
}

// The value of the ramp source at texture x u (voxels hold round(255 (i + 0.5)/64), range
// [2, 253]), normalised by the value range, as the model reconstructs it.
double ramp_s(double u) {
  double c = std::clamp(u * 64 - 0.5, 0.0, 63.0);
  int i = std::min(int(c), 62);
  auto v = [](int k) { return std::round(255.0 * (k + 0.5) / 64); };
  double val = v(i) + (c - i) * (v(i + 1) - v(i));
  return (val - v(0)) / (v(63) - v(0));
}

TEST(ReferenceModes, SliceReadsTheRampBack) {
  // The box is 1 x 0.25 x 0.25; a slice of width 1 through its centre spans x in [-0.5, 0.5].
  FrameParams p = params(32, 8, R"({"slice": {"origin": [0, 0, 0], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1}})");
  ImageRGBA img = render(p, default_camera());
  for (int px = 0; px < 32; ++px) {
    double u = (px + 0.5) / 32;
    EXPECT_NEAR(img.px(px, 4)[0], ramp_s(u), 1e-6) << px;
    EXPECT_EQ(img.px(px, 4)[3], 1.0f);
  }
  // A plane above the box (half height 0.125) shows nothing.
  p = params(32, 8, R"({"slice": {"origin": [0, 0, 0.2], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1}})");
  img = render(p, default_camera());
  for (float v : img.rgba) EXPECT_EQ(v, 0.0f);
}

TEST(ReferenceModes, MipAlongTheRampStopsAtTheClipPlane) {
  Camera cam;
  cam.eye = {2, 0, 0};
  cam.target = {0, 0, 0};
  cam.up = {0, 0, 1};
  cam.projection = Projection::Orthographic;
  cam.height = 0.2;
  FrameParams p = params(4, 4, R"({"mode": "mip", "clip": [{"normal": [1, 0, 0], "offset": 0.1}]})");
  ImageRGBA img = render(p, cam);
  // Rays along -x: the largest s kept is at the last sample with x <= 0.1 (u = 0.6), within a
  // step (half a voxel, 1/128 in u) of it. A = a(m) = m, C = A rgb(m) = m^2.
  double lo = ramp_s(0.6 - 1.0 / 128), hi = ramp_s(0.6);
  for (int py = 0; py < 4; ++py)
    for (int px = 0; px < 4; ++px) {
      float a = img.px(px, py)[3];
      EXPECT_GE(a, lo - 1e-6);
      EXPECT_LE(a, hi + 1e-6);
      EXPECT_NEAR(img.px(px, py)[0], a * a, 1e-6);
    }
  // MinIP with the plane turned round keeps x >= 0.1: the smallest is just past it.
  p = params(4, 4, R"({"mode": "minip", "clip": [{"normal": [-1, 0, 0], "offset": -0.1}]})");
  img = render(p, cam);
  EXPECT_GE(img.px(1, 1)[3], ramp_s(0.6) - 1e-6);
  EXPECT_LE(img.px(1, 1)[3], ramp_s(0.6 + 1.0 / 128) + 1e-6);
}

TEST(ReferenceModes, IsoSurfaceSitsWhereTheRampCrossesTheValue) {
  Camera cam;
  cam.eye = {-2, 0, 0};
  cam.target = {0, 0, 0};
  cam.up = {0, 0, 1};
  cam.projection = Projection::Orthographic;
  cam.height = 0.2;
  // The ramp rises along the ray; value 128 lies near u = 0.5 (x = 0).
  FrameParams p = params(4, 4, R"({"mode": "iso", "iso": 128})");
  Camera c = cam;
  RendererConfig cfg;
  cfg.engine = Engine::Reference;
  cfg.threads = 1;
  auto r = make_reference_renderer(ramp(), cfg);
  Converged cv = run_frame(*r, c, default_tf(), p);
  ASSERT_TRUE(cv.converged);
  // The crossing of the trilinear ramp: val(c) = 128 with c = u 64 - 0.5, so x = u - 0.5, and the
  // ray starts at the box face x = -0.5 at t = 1.5.
  auto v = [](int k) { return std::round(255.0 * (k + 0.5) / 64); };
  int i = 0;
  while (v(i + 1) < 128) ++i;
  double cc = i + (128 - v(i)) / (v(i + 1) - v(i));
  double t_expect = 1.5 + (cc + 0.5) / 64;
  // Linear interpolation between samples half a voxel apart misses the ramp's kinks by a
  // fraction of a voxel.
  for (float d : r->depth_layer()) EXPECT_NEAR(d, t_expect, 0.25 / 64);
  // Opaque; the gradient is along x, the light along x: full diffuse plus the specular.
  double s_iso = (128 - v(0)) / (v(63) - v(0));
  EXPECT_EQ(cv.last.px(2, 2)[3], 1.0f);
  EXPECT_NEAR(cv.last.px(2, 2)[0], s_iso * 1.0 + 0.2, 1e-5);
}

}  // namespace
}  // namespace gridleap::test
