#include "core/image.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace gridleap {

void rgb8_pixel(const float* p, const float background[3], uint8_t* out) {
  for (int c = 0; c < 3; ++c) {
    float x = p[c] + (1.0f - p[3]) * background[c];
    out[c] = uint8_t(std::lround(255.0f * std::clamp(x, 0.0f, 1.0f)));
  }
}

std::vector<uint8_t> to_rgb8(const ImageRGBA& img, const float background[3]) {
  std::vector<uint8_t> out(size_t(img.width) * img.height * 3);
  for (size_t i = 0, n = size_t(img.width) * img.height; i < n; ++i) rgb8_pixel(&img.rgba[i * 4], background, &out[i * 3]);
  return out;
}

double psnr_rgb8(const ImageRGBA& a, const ImageRGBA& b) {
  GL_CHECK(a.width == b.width && a.height == b.height);
  const float black[3] = {0, 0, 0};
  auto x = to_rgb8(a, black), y = to_rgb8(b, black);
  double se = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    double d = double(x[i]) - double(y[i]);
    se += d * d;
  }
  if (se == 0) return std::numeric_limits<double>::infinity();
  double mse = se / double(x.size());
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

double psnr_rgb8_covered(const ImageRGBA& a, const ImageRGBA& b, size_t* covered) {
  GL_CHECK(a.width == b.width && a.height == b.height);
  const float black[3] = {0, 0, 0};
  auto x = to_rgb8(a, black), y = to_rgb8(b, black);
  double se = 0;
  size_t n = 0;
  for (size_t i = 0; i < size_t(a.width) * size_t(a.height); ++i) {
    if (!(a.rgba[4 * i + 3] > 0.0f) && !(b.rgba[4 * i + 3] > 0.0f)) continue;
    ++n;
    for (size_t c = 0; c < 3; ++c) {
      double d = double(x[3 * i + c]) - double(y[3 * i + c]);
      se += d * d;
    }
  }
  if (covered) *covered = n;
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / (se / double(3 * n)));
}

}  // namespace gridleap
