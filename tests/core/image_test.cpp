#include "core/image.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gridleap {
namespace {

// Two 4x1 images: pixel 0 transparent in both (left out), pixel 1 covered in one only, pixels
// 2 and 3 in both; the squared 8-bit differences are counted by hand.
TEST(Image, CoveredPsnrCountsOnlyThePixelsEitherImageCovers) {
  ImageRGBA a(4, 1), b(4, 1);
  auto set = [](ImageRGBA& im, int x, float r, float g, float bl, float al) {
    float* p = im.px(x, 0);
    p[0] = r, p[1] = g, p[2] = bl, p[3] = al;
  };
  set(a, 1, 10 / 255.0f, 0, 0, 0.5f);
  set(a, 2, 100 / 255.0f, 50 / 255.0f, 0, 1);
  set(b, 2, 103 / 255.0f, 50 / 255.0f, 0, 1);
  set(a, 3, 0, 0, 200 / 255.0f, 1);
  set(b, 3, 0, 0, 196 / 255.0f, 1);
  size_t n = 0;
  double db = psnr_rgb8_covered(a, b, &n);
  EXPECT_EQ(n, 3u);
  double mse = (10.0 * 10 + 3 * 3 + 4 * 4) / 9.0;
  EXPECT_NEAR(db, 10 * std::log10(255.0 * 255.0 / mse), 1e-9);
  double all = 10 * std::log10(255.0 * 255.0 / ((10.0 * 10 + 3 * 3 + 4 * 4) / 12.0));
  EXPECT_NEAR(psnr_rgb8(a, b), all, 1e-9) << "the whole-image PSNR counts the black pixel too";
  EXPECT_TRUE(std::isinf(psnr_rgb8_covered(a, a)));
}

}  // namespace
}  // namespace gridleap
