// Rendering model sections 8-11 (modes, clipping, jitter, slices): the Vulkan renderer against
// the CPU reference renderer, two implementations of the model written apart, at full
// resolution; and the leaping each mode allows, which must cut samples without changing the
// picture. ctest runs these with both pool layouts.
#include <gtest/gtest.h>

#include "core/volume.h"
#include "render/render_params.h"
#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

Camera persp() {
  Camera c;
  c.eye = {1.2, 0.9, 1.6};
  c.up = {0, 1, 0};
  c.fov_y = 35;
  return c;
}

std::shared_ptr<MemorySource> source() {
  return std::make_shared<MemorySource>(Dims3{56, 44, 40}, std::array<double, 3>{1, 1, 1.25}, blobs, true, 16);
}

// PSNR of the 8-bit pictures over the pixels the volume covers (either renderer drew something
// there, or the reference's ray met the box): the background would only inflate it.
double covered_psnr(const ImageRGBA& a, const ImageRGBA& b, const std::vector<float>& ref_class) {
  const float black[3] = {0, 0, 0};
  auto x = to_rgb8(a, black), y = to_rgb8(b, black);
  double se = 0;
  size_t n = 0;
  for (size_t i = 0; i < size_t(a.width) * a.height; ++i) {
    if (ref_class[i] == 0 && a.rgba[4 * i + 3] == 0 && b.rgba[4 * i + 3] == 0) continue;
    for (int c = 0; c < 3; ++c) {
      double d = double(x[3 * i + c]) - double(y[3 * i + c]);
      se += d * d;
    }
    n += 3;
  }
  EXPECT_GT(n, 300u) << "the view covers the volume";
  if (se == 0) return 99.0;
  return 10.0 * std::log10(255.0 * 255.0 / (se / double(n)));
}

struct Both {
  double db = 0;
  uint64_t vk_samples = 0, ref_samples = 0;
  float ref_lod_max = 0;  // the coarsest mean level of the reference's pixels
  ImageRGBA vk, ref;
};

Both render_both(std::shared_ptr<MemorySource> src, FrameRenderer& vk, const FrameParams& p,
                 const TransferFunction& tf = test_tf()) {
  Both b;
  RendererConfig rc;
  rc.engine = Engine::Reference;
  rc.threads = 2;
  rc.brick = 16;
  auto ref = make_reference_renderer(src, rc);
  Converged r = run_frame(*ref, persp(), tf, p);
  Converged v = run_frame(vk, persp(), tf, p);
  EXPECT_TRUE(r.converged && v.converged);
  b.db = covered_psnr(v.last, r.last, ref->class_layer());
  // The samples of the same frame once its bricks are resident (a cold frame's first passes
  // sample coarser levels before the ones that converge).
  Converged warm = run_frame(vk, persp(), tf, p);
  EXPECT_EQ(warm.passes, 1);
  b.vk_samples = warm.total.samples;
  b.ref_samples = r.total.samples;
  b.vk = v.last;
  b.ref = r.last;
  for (float l : ref->lod_layer()) b.ref_lod_max = std::max(b.ref_lod_max, l);
  return b;
}

FrameParams frame(const std::string& modes_json) {
  FrameParams p;
  p.width = 64;
  p.height = 48;
  p.full_res = true;
  p.max_passes = 60;
  apply_mode_json(nlohmann::json::parse(modes_json), p.modes);
  return p;
}

constexpr const char* kCut =
    R"("clip": [{"normal": [1, 0.3, 0], "offset": 0.05}, {"normal": [0, 0, -1], "offset": 0.3}],
       "crop": [0.1, 0, 0, 1, 0.85, 0.9])";

TEST(VulkanModes, EachModeAgreesWithTheReference) {
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  for (std::string mode : {R"("mode": "dvr")", R"("mode": "mip")", R"("mode": "minip")", R"("mode": "iso", "iso": 110)"})
    for (std::string extra : {std::string(""), std::string(", ") + kCut + R"(, "jitter": true)"}) {
      std::string js = "{" + mode + extra + "}";
      Both b = render_both(src, *vk, frame(js));
      // Near what the renderers reach (texel buffer 72-77 dB, atlas 61.7-64 dB, MinIP and iso
      // higher); half a voxel's shift of MIP's samples reads 52-55 dB.
      EXPECT_GE(b.db, 58.0) << js;
    }
  // Jitter alone moves the samples of a DVR frame (and the renderers still agree); a coarse
  // step shows it.
  FrameParams coarse = frame(R"({"mode": "dvr"})");
  coarse.step = 2;
  Both plain = render_both(src, *vk, coarse);
  coarse.modes.jitter = true;
  Both jit = render_both(src, *vk, coarse);
  EXPECT_GE(jit.db, 50.0);
  EXPECT_LT(psnr_rgb8(plain.ref, jit.ref), 70.0) << "jitter changes the picture";
}

TEST(VulkanModes, ShadedDvrWithClipAgrees) {
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  FrameParams p = frame(std::string("{") + kCut + "}");
  p.shading = true;
  EXPECT_GE(render_both(src, *vk, p).db, 50.0);
}

TEST(VulkanModes, SlicesAgreeWithTheReference) {
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  double r = std::sqrt(0.5);
  for (std::string js : {std::string(R"({"slice": {"origin": [0, 0, 0.05], "right": [1, 0, 0], "up": [0, 1, 0], "width": 1.2}})"),
                         std::string(R"({"slice": {"origin": [0.05, -0.1, 0], "right": [)") + std::to_string(r) + ", " +
                             std::to_string(r) + R"(, 0], "up": [0, 0, 1], "width": 0.9}, )" + kCut + "}"}) {
    FrameParams p = frame(js);
    Both b = render_both(src, *vk, p);
    EXPECT_GE(b.db, 50.0) << js;
    EXPECT_LE(b.vk_samples, uint64_t(p.width) * p.height) << "a slice is a ray of one sample";
    // Adaptive: the slice's level is the coarsest within pixel_error pixels of w / W (model
    // section 11), the same in both renderers (render/level_choice.h); converged, it is close
    // to the full-resolution picture.
    p.full_res = false;
    p.pixel_error = 2;
    Both a = render_both(src, *vk, p);
    // Level 1 (reference step 2 delta, section 2) is due where it is within pixel_error pixels.
    double delta = volume_geometry(src->info().dims, src->info().spacing).delta;
    bool coarse = 2 * delta <= p.pixel_error * p.modes.slice->width / p.width;
    EXPECT_EQ(a.ref_lod_max > 0.0f, coarse) << js << ": the slice's level from its pixel size";
    EXPECT_GE(a.db, 50.0) << js << ": both renderers sample the slice's level";
    EXPECT_GE(psnr_rgb8(a.vk, b.ref), 25.0) << js;
  }
}

TEST(VulkanModes, LeapingCutsSamplesOfMipAndIso) {
  // The reference samples every position; the Vulkan renderer leaps what the mode allows (MIP:
  // cells below the ray's maximum; iso: bricks and cells whose range excludes the value).
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  for (std::string js : {R"({"mode": "mip"})", R"({"mode": "iso", "iso": 150})"}) {
    Both b = render_both(src, *vk, frame(js));
    EXPECT_GE(b.db, 50.0) << js;
    EXPECT_LT(double(b.vk_samples), 0.7 * double(b.ref_samples)) << js << ": " << b.vk_samples << " vs " << b.ref_samples;
  }
}

TEST(VulkanModes, MipLeapsWhatTheTfHidesBelow) {
  // MIP shows a(m): with no opacity below 0.5, what lies there cannot change the picture (where it
  // would become m, a(m) = 0 either way), so bricks and cells whose largest value is below it are
  // leapt. The same frame with opacity everywhere takes more samples. (MinIP's mirror image is
  // held by the agreement above and Classify's tests: on this source its rays stop at the zero
  // background at once.)
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  TransferFunction hidden = test_tf(), all = test_tf();
  hidden.opacity = {{0.0, 0.0}, {0.5, 0.0}, {0.55, 0.4}, {1.0, 0.6}};
  all.opacity = {{0.0, 0.05}, {1.0, 0.6}};
  Both h = render_both(src, *vk, frame(R"({"mode": "mip"})"), hidden);
  Both a = render_both(src, *vk, frame(R"({"mode": "mip"})"), all);
  EXPECT_GE(h.db, 50.0);
  EXPECT_GE(a.db, 50.0);
  EXPECT_LT(double(h.vk_samples), 0.8 * double(a.vk_samples)) << h.vk_samples << " vs " << a.vk_samples;
  EXPECT_EQ(h.ref_samples, a.ref_samples) << "the reference leaps nothing";
}

TEST(VulkanModes, MipRaysEndAtTheTfRangesEnd) {
  // A TF range that ends below the data's largest value: rays whose extreme reaches it (s = 1)
  // can meet nothing larger, end there and are classed saturated; the picture is the
  // reference's, which marches on to the end of every ray.
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  auto vr = src->info().value_range;
  for (std::string js : {R"({"mode": "mip"})", R"({"mode": "minip"})"}) {
    TransferFunction tf = test_tf();
    tf.opacity = {{0.0, 0.1}, {1.0, 0.3}};  // MinIP: the zero background is visible
    bool mip = js.find("minip") == std::string::npos;
    tf.range = mip ? std::array<double, 2>{vr[0], vr[0] + 0.45 * (vr[1] - vr[0])}
                   : std::array<double, 2>{vr[0] + 0.3 * (vr[1] - vr[0]), vr[1]};
    Both b = render_both(src, *vk, frame(js), tf);
    EXPECT_GE(b.db, 50.0) << js;
    const std::vector<float>& cls = vk->class_layer();
    const double end_a = tf.opacity_at(mip ? 1.0 : 0.0);
    size_t saturated = 0, shown = 0;
    for (size_t i = 0; i < cls.size(); ++i) {
      if (b.vk.rgba[4 * i + 3] != 0) ++shown;
      if (cls[i] != 2.0f) continue;
      ++saturated;
      EXPECT_NEAR(b.vk.rgba[4 * i + 3], end_a, 1e-3) << js << ": a saturated ray shows the TF's end, pixel " << i;
    }
    EXPECT_GT(saturated, shown / 10) << js << ": rays through the blobs reach the range's end";
  }
}

TEST(VulkanModes, AdaptiveModesConvergeCloseToFullResolution) {
  auto src = source();
  auto vk = make_vulkan_renderer(src, vcfg(16));
  for (std::string js : {R"({"mode": "mip"})", R"({"mode": "iso", "iso": 110})"}) {
    FrameParams full = frame(js);
    FrameParams adaptive = full;
    adaptive.full_res = false;
    Converged f = run_frame(*vk, persp(), test_tf(), full);
    Converged a = run_frame(*vk, persp(), test_tf(), adaptive);
    EXPECT_TRUE(a.converged);
    EXPECT_GE(psnr_rgb8(a.last, f.last), 25.0) << js;
  }
}

}  // namespace
}  // namespace gridleap::test
