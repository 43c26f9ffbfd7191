// The Vulkan renderer on the project's real brick sources: procedural fields (float32 and
// uint8) and a store imported from a volume the test makes (int16, anisotropic), against the
// project's reference renderer (and the test's naive raycaster, which reads through read_box).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "render/vulkan_support_test.h"
#include "store/importer.h"

namespace gridleap::test {
namespace {

// The blobs field as int16 with negative values, spacing (1, 1, 1.5).
class BlobReader : public VolumeReader {
 public:
  explicit BlobReader(Dims3 d) {
    info_.dims = d;
    info_.dtype = DType::I16;
    info_.spacing = {1, 1, 1.5};
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override {
    auto* o = static_cast<int16_t*>(out);
    const Dims3& d = info_.dims;
    size_t q = 0;
    for (int64_t k = z0; k < z0 + n; ++k)
      for (int64_t j = 0; j < d[1]; ++j)
        for (int64_t i = 0; i < d[0]; ++i)
          o[q++] = int16_t(std::lround(3000.0 * blobs((i + 0.5) / d[0], (j + 0.5) / d[1], (k + 0.5) / d[2]) - 1000.0));
  }

 private:
  VolumeInfo info_;
};

struct TempStore {
  std::filesystem::path dir;
  std::string path;
  TempStore() {
    dir = std::filesystem::temp_directory_path() / ("gridleap_vk_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    path = (dir / "blobs.glstore").string();
    BlobReader r({72, 60, 40});
    ImportOptions o;
    o.brick = 32;
    o.ghost = 1;
    o.progress = false;
    o.threads = 2;
    import_volume(r, o, path);
  }
  ~TempStore() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

Camera persp() {
  Camera c;
  c.eye = {1.1, -0.8, 1.7};
  c.up = {0, 0, 1};
  c.fov_y = 34;
  return c;
}

Camera ortho() {
  Camera c;
  c.eye = {-1.2, 1.1, -0.9};
  c.up = {0, 1, 0};
  c.projection = Projection::Orthographic;
  c.height = 1.25;
  return c;
}

void check_source(std::shared_ptr<BrickSource> src, const TransferFunction& tf, int brick) {
  auto r = make_vulkan_renderer(src, vcfg(brick));
  for (const Camera& cam : {persp(), ortho()})
    for (bool shading : {false, true}) {
      SCOPED_TRACE(std::string(cam.projection == Projection::Orthographic ? "ortho" : "persp") +
                   (shading ? " shaded" : " unshaded"));
      FrameParams p;
      p.width = 64;
      p.height = 48;
      p.shading = shading;
      p.full_res = true;
      p.max_passes = 100;
      ImageRGBA ref = reference_render(src, cam, tf, p);
      EXPECT_GE(psnr_rgb8_covered(naive_render(*src, cam, tf, p), ref), 50.0) << "the two oracles agree";
      Converged full = run_frame(*r, cam, tf, p);
      ASSERT_TRUE(full.converged);
      double db_full = psnr_rgb8_covered(full.last, ref);
      EXPECT_GE(db_full, full_res_floor_db());
      p.full_res = false;
      p.pixel_error = 1;  // the default bound: at most one pixel of error
      Converged adaptive = run_frame(*r, cam, tf, p);
      ASSERT_TRUE(adaptive.converged);
      double db_adaptive = psnr_rgb8_covered(adaptive.last, reference_frame(src, cam, tf, p).image);
      EXPECT_GE(db_adaptive, kAdaptiveFloorDb);
      std::printf("%s %s: full resolution %.1f dB, adaptive %.1f dB\n", src->info().spec.c_str(),
                  (cam.projection == Projection::Orthographic ? "ortho" : "persp"), db_full, db_adaptive);
    }
}

TEST(VulkanSources, MarschnerLobbFloat32) {
  TransferFunction tf;
  tf.colors = {{0, 0.2, 0.3, 1.0}, {1, 1.0, 0.8, 0.2}};
  tf.opacity = {{0, 0}, {0.45, 0}, {0.7, 0.2}, {1, 0.5}};
  check_source(open_source("procedural:marschner-lobb?size=48&brick=16"), tf, 16);
}

TEST(VulkanSources, MandelbulbUint8) {
  TransferFunction tf;
  tf.colors = {{0, 0.9, 0.4, 0.2}, {1, 1.0, 1.0, 0.9}};
  tf.opacity = {{0, 0}, {0.3, 0}, {0.6, 0.4}, {1, 0.9}};
  check_source(open_source("procedural:mandelbulb?size=64&brick=32"), tf, 32);
}

TEST(VulkanSources, ImportedInt16Store) {
  TempStore store;
  auto src = open_source(store.path, 64 << 20);
  ASSERT_EQ(src->info().dtype, DType::I16);
  TransferFunction tf = test_tf();
  check_source(src, tf, 16);
}

}  // namespace
}  // namespace gridleap::test
