#include "render/brick_data.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "gridleap_shared.h"

namespace gridleap {
namespace {

template <typename T>
void expand_corners(const void* in, int S, void* out) {
  const T* v = static_cast<const T*>(in);
  T* o = static_cast<T*>(out);
  auto at = [&](int x, int y, int z) { return v[size_t(x) + size_t(S) * (size_t(y) + size_t(S) * size_t(z))]; };
  for (int z = 0; z < S; ++z) {
    for (int y = 0; y < S; ++y) {
      int y1 = std::min(y + 1, S - 1);
      for (int x = 0; x < S; ++x, o += 4) {
        int x1 = std::min(x + 1, S - 1);
        o[0] = at(x, y, z), o[1] = at(x1, y, z), o[2] = at(x, y1, z), o[3] = at(x1, y1, z);
      }
    }
  }
}

template <typename T>
std::array<float, 2> minmax_of(const void* p, size_t n) {
  const T* v = static_cast<const T*>(p);
  T lo = v[0], hi = v[0];
  for (size_t i = 1; i < n; ++i) {
    lo = std::min(lo, v[i]);
    hi = std::max(hi, v[i]);
  }
  return {float(lo), float(hi)};
}

// Value ranges of the CELL^3 cells of a slot's brick (S^3 voxels, GHOST ghosts per side),
// quantised conservatively to 16 bits over [vmin, vmin + 65535 / vscale], over the local voxels
// [first(c), last(c)] of each axis, into out[kCellRangeValues * cell + at] (qmin) and the next
// (qmax). Separable, and in the values' own type: planes first, then rows, then columns, so that
// the two long passes run over whole contiguous planes and rows (vectorised: a loader spent a
// third of its time here when the columns came first).
template <typename T, typename First, typename Last>
void cell_ranges_over(const void* p, int S, int cb, double vmin, double vscale, First first, Last last, uint16_t* out) {
  const T* v = static_cast<const T*>(p);
  const size_t plane = size_t(S) * S;
  auto fold = [](T* lo, T* hi, const T* src, size_t n) {
    for (size_t q = 0; q < n; ++q) {
      lo[q] = std::min(lo[q], src[q]);
      hi[q] = std::max(hi[q], src[q]);
    }
  };
  std::vector<T> zlo(size_t(cb) * plane), zhi(zlo.size());  // [cz][y][x]
  for (int cz = 0; cz < cb; ++cz) {
    T *lo = zlo.data() + cz * plane, *hi = zhi.data() + cz * plane;
    std::copy_n(v + size_t(first(cz)) * plane, plane, lo);
    std::copy_n(v + size_t(first(cz)) * plane, plane, hi);
    for (int z = first(cz) + 1; z <= last(cz); ++z) fold(lo, hi, v + size_t(z) * plane, plane);
  }
  std::vector<T> ylo(size_t(cb) * cb * S), yhi(ylo.size());  // [cz][cy][x]
  for (int cz = 0; cz < cb; ++cz)
    for (int cy = 0; cy < cb; ++cy) {
      T *lo = ylo.data() + (size_t(cz) * cb + cy) * S, *hi = yhi.data() + (size_t(cz) * cb + cy) * S;
      std::copy_n(zlo.data() + cz * plane + size_t(first(cy)) * S, S, lo);
      std::copy_n(zhi.data() + cz * plane + size_t(first(cy)) * S, S, hi);
      for (int y = first(cy) + 1; y <= last(cy); ++y) {
        const T* rlo = zlo.data() + cz * plane + size_t(y) * S;
        const T* rhi = zhi.data() + cz * plane + size_t(y) * S;
        for (int x = 0; x < S; ++x) {
          lo[x] = std::min(lo[x], rlo[x]);
          hi[x] = std::max(hi[x], rhi[x]);
        }
      }
    }
  for (int cz = 0; cz < cb; ++cz)
    for (int cy = 0; cy < cb; ++cy) {
      const T* lo = ylo.data() + (size_t(cz) * cb + cy) * S;
      const T* hi = yhi.data() + (size_t(cz) * cb + cy) * S;
      for (int cx = 0; cx < cb; ++cx) {
        T l = lo[first(cx)], h = hi[first(cx)];
        for (int x = first(cx) + 1; x <= last(cx); ++x) l = std::min(l, lo[x]), h = std::max(h, hi[x]);
        double qlo = std::floor((double(l) - vmin) * vscale), qhi = std::ceil((double(h) - vmin) * vscale);
        size_t c = (size_t(cz) * cb + cy) * cb + cx;
        out[kCellRangeValues * c] = uint16_t(std::clamp(qlo, 0.0, 65535.0));
        out[kCellRangeValues * c + 1] = uint16_t(std::clamp(qhi, 0.0, 65535.0));
      }
    }
}

// Both ranges of cell_ranges (brick_data.h): with a voxel of slack, and what a sample reads.
template <typename T>
void cell_ranges_of(const void* p, int S, int cb, double vmin, double vscale, uint16_t* out) {
  const int C = int(gpu::CELL), G = int(gpu::GHOST);
  cell_ranges_over<T>(p, S, cb, vmin, vscale, [&](int c) { return C * c + G - 1; }, [&](int c) { return C * c + C + 1 + G; }, out);
  // A sample in cell c sits at local coordinates [C c, C c + C) (the first cell from -0.5) and
  // interpolates the voxels up to one past it.
  cell_ranges_over<T>(p, S, cb, vmin, vscale, [&](int c) { return C * c + G - (c == 0 ? 1 : 0); },
                      [&](int c) { return C * c + C + G; }, out + 2);
}

}  // namespace

// Native types go to the atlas unconverted except int16, shifted to uint16 so that UNORM maps
// every value exactly (SNORM would fold -32768 onto -32767).
VoxelFormat voxel_format(DType t) {
  switch (t) {
    case DType::U8: return {VK_FORMAT_R8_UNORM, 1, 255.0, 0.0};
    case DType::U16: return {VK_FORMAT_R16_UNORM, 2, 65535.0, 0.0};
    case DType::I16: return {VK_FORMAT_R16_UNORM, 2, 65535.0, -32768.0};
    case DType::F32: return {VK_FORMAT_R32_SFLOAT, 4, 1.0, 0.0};
  }
  return {VK_FORMAT_R8_UNORM, 1, 255.0, 0.0};
}

void expand_corners(size_t bytes, const void* in, int S, void* out) {
  switch (bytes) {
    case 1: return expand_corners<uint8_t>(in, S, out);
    case 2: return expand_corners<uint16_t>(in, S, out);
    default: return expand_corners<uint32_t>(in, S, out);
  }
}

std::array<float, 2> brick_minmax(DType t, const void* p, size_t n) {
  switch (t) {
    case DType::U8: return minmax_of<uint8_t>(p, n);
    case DType::U16: return minmax_of<uint16_t>(p, n);
    case DType::I16: return minmax_of<int16_t>(p, n);
    case DType::F32: return minmax_of<float>(p, n);
  }
  return {0, 0};
}

void cell_ranges(DType t, const void* p, int S, int cb, double vmin, double vscale, uint16_t* out) {
  switch (t) {
    case DType::U8: return cell_ranges_of<uint8_t>(p, S, cb, vmin, vscale, out);
    case DType::U16: return cell_ranges_of<uint16_t>(p, S, cb, vmin, vscale, out);
    case DType::I16: return cell_ranges_of<int16_t>(p, S, cb, vmin, vscale, out);
    case DType::F32: return cell_ranges_of<float>(p, S, cb, vmin, vscale, out);
  }
}

}  // namespace gridleap
