#pragma once
// A rendered frame: premultiplied linear colour C and alpha A per pixel (model section 6).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace gridleap {

struct ImageRGBA {
  int width = 0, height = 0;
  std::vector<float> rgba;  // 4 floats per pixel, row 0 at the top
  ImageRGBA() = default;
  ImageRGBA(int w, int h) : width(w), height(h), rgba(size_t(w) * h * 4, 0.0f) {}
  float* px(int x, int y) { return &rgba[(size_t(y) * width + x) * 4]; }
  const float* px(int x, int y) const { return &rgba[(size_t(y) * width + x) * 4]; }
};

// PNG/JPEG pixels: C + (1 - A) * background, round(255 * clamp(x, 0, 1)); 3 bytes per pixel.
std::vector<uint8_t> to_rgb8(const ImageRGBA& img, const float background[3]);
// One pixel of it, for renderers that convert from their own buffers.
void rgb8_pixel(const float* rgba, const float background[3], uint8_t* out);

// PSNR in dB over the 8-bit composited images (background black); inf when identical.
double psnr_rgb8(const ImageRGBA& a, const ImageRGBA& b);
// The same over the pixels the volume covers, those where either image has A > 0: the black
// around the volume agrees trivially and would dilute a difference. *covered (if given) gets
// their count; inf when they agree exactly (or none is covered).
double psnr_rgb8_covered(const ImageRGBA& a, const ImageRGBA& b, size_t* covered = nullptr);

}  // namespace gridleap
