#pragma once
// One coarse z-slice of level L+1 from one or two z-slices of level L (rendering model
// section 2): the mean of the children that exist; integers floor(mean + 0.5), float32 the
// mean (summed in double) rounded to float.
#include <cmath>
#include <cstdint>

#include "core/dtype.h"

namespace gridleap {

template <class T>
void downsample_slice(const T* a, const T* b, int64_t nx, int64_t ny, bool hx, bool hy, T* out) {
  const int64_t cx = hx ? (nx + 1) / 2 : nx, cy = hy ? (ny + 1) / 2 : ny;
  for (int64_t J = 0; J < cy; ++J) {
    int64_t y0 = hy ? 2 * J : J, y1 = hy ? std::min(2 * J + 1, ny - 1) : J;
    for (int64_t I = 0; I < cx; ++I) {
      int64_t x0 = hx ? 2 * I : I, x1 = hx ? std::min(2 * I + 1, nx - 1) : I;
      double sum = 0;
      int cnt = 0;
      for (const T* s : {a, b}) {
        if (!s) continue;
        for (int64_t y = y0; y <= y1; ++y)
          for (int64_t x = x0; x <= x1; ++x) {
            sum += double(s[y * nx + x]);
            ++cnt;
          }
      }
      // cnt is 1, 2, 4 or 8: the division is exact in double
      double mean = sum / cnt;
      if constexpr (std::is_floating_point_v<T>)
        out[J * cx + I] = T(mean);
      else
        out[J * cx + I] = T(std::floor(mean + 0.5));
    }
  }
}

inline void downsample_slice(DType t, const void* a, const void* b, int64_t nx, int64_t ny, bool hx,
                             bool hy, void* out) {
  switch (t) {
    case DType::U8:
      return downsample_slice(static_cast<const uint8_t*>(a), static_cast<const uint8_t*>(b), nx, ny, hx, hy,
                              static_cast<uint8_t*>(out));
    case DType::U16:
      return downsample_slice(static_cast<const uint16_t*>(a), static_cast<const uint16_t*>(b), nx, ny, hx,
                              hy, static_cast<uint16_t*>(out));
    case DType::I16:
      return downsample_slice(static_cast<const int16_t*>(a), static_cast<const int16_t*>(b), nx, ny, hx, hy,
                              static_cast<int16_t*>(out));
    case DType::F32:
      return downsample_slice(static_cast<const float*>(a), static_cast<const float*>(b), nx, ny, hx, hy,
                              static_cast<float*>(out));
  }
}

}  // namespace gridleap
