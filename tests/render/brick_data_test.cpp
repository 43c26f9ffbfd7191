// The host side of a brick's trip to the pool, and classification, against naive loops: no GPU.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "gridleap_shared.h"
#include "render/brick_data.h"
#include "render/classify.h"

namespace gridleap {
namespace {

TEST(BrickData, CornerRecordsHoldTheFourCornersOfEachVoxel) {
  const int S = 12;
  std::mt19937 rng(3);
  std::vector<uint16_t> v(size_t(S) * S * S);
  for (auto& x : v) x = uint16_t(rng());
  std::vector<uint16_t> rec(4 * v.size());
  expand_corners(2, v.data(), S, rec.data());
  auto at = [&](int x, int y, int z) { return v[size_t(x) + S * (size_t(y) + S * size_t(z))]; };
  for (int z = 0; z < S; ++z)
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const uint16_t* r = &rec[4 * (size_t(x) + S * (size_t(y) + S * size_t(z)))];
        int x1 = std::min(x + 1, S - 1), y1 = std::min(y + 1, S - 1);
        ASSERT_EQ(r[0], at(x, y, z));
        ASSERT_EQ(r[1], at(x1, y, z));
        ASSERT_EQ(r[2], at(x, y1, z));
        ASSERT_EQ(r[3], at(x1, y1, z));
      }
}

TEST(BrickData, CellRangesCoverEveryVoxelASampleInTheCellReads) {
  const int b = 16, S = b + 2 * int(gpu::GHOST), cb = b / int(gpu::CELL);
  std::mt19937 rng(7);
  std::vector<float> v(size_t(S) * S * S);
  for (auto& x : v) x = std::uniform_real_distribution<float>(-3.0f, 5.0f)(rng);
  const double vmin = -3.0, vscale = 65535.0 / 8.0;
  std::vector<uint16_t> q(kCellRangeValues * size_t(cb) * cb * cb);
  cell_ranges(DType::F32, v.data(), S, cb, vmin, vscale, q.data());
  auto mm = brick_minmax(DType::F32, v.data(), v.size());
  EXPECT_EQ(mm[0], *std::min_element(v.begin(), v.end()));
  EXPECT_EQ(mm[1], *std::max_element(v.begin(), v.end()));
  for (int cz = 0; cz < cb; ++cz)
    for (int cy = 0; cy < cb; ++cy)
      for (int cx = 0; cx < cb; ++cx) {
        // Naive: the voxels [CELL*c - 1, CELL*(c+1) + 1] of each axis, local to the ghosted brick.
        float lo = 1e30f, hi = -1e30f;
        int c[3] = {cx, cy, cz}, a[3], e[3];
        for (int k = 0; k < 3; ++k) {
          a[k] = int(gpu::CELL) * c[k] + int(gpu::GHOST) - 1;
          e[k] = int(gpu::CELL) * c[k] + int(gpu::CELL) + 1 + int(gpu::GHOST);
        }
        for (int z = a[2]; z <= e[2]; ++z)
          for (int y = a[1]; y <= e[1]; ++y)
            for (int x = a[0]; x <= e[0]; ++x) {
              float w = v[size_t(x) + S * (size_t(y) + S * size_t(z))];
              lo = std::min(lo, w);
              hi = std::max(hi, w);
            }
        size_t i = size_t(cx) + cb * (size_t(cy) + cb * size_t(cz));
        double qlo = vmin + q[kCellRangeValues * i] / vscale, qhi = vmin + q[kCellRangeValues * i + 1] / vscale;
        EXPECT_LE(qlo, lo);
        EXPECT_GE(qhi, hi);
        EXPECT_LT(lo - qlo, 2 / vscale);  // conservative by at most a quantum
        EXPECT_LT(qhi - hi, 2 / vscale);
        // The second range: the voxels trilinear samples inside the cell read, the cell's
        // sample positions as the shader puts them (local [CELL*c, CELL*(c+1)), the brick's first
        // cell from -0.5), voxels floor(p) and floor(p) + 1 on each axis.
        std::set<int> reads[3];
        for (int k = 0; k < 3; ++k) {
          double p0 = c[k] == 0 ? -0.5 : double(gpu::CELL) * c[k];
          for (double p = p0; p < double(gpu::CELL) * (c[k] + 1); p += 0.125) {
            int f = int(std::floor(p)) + int(gpu::GHOST);
            reads[k].insert(f);
            reads[k].insert(f + 1);
          }
        }
        float slo = 1e30f, shi = -1e30f;
        for (int z : reads[2])
          for (int y : reads[1])
            for (int x : reads[0]) {
              float w = v[size_t(x) + S * (size_t(y) + S * size_t(z))];
              slo = std::min(slo, w);
              shi = std::max(shi, w);
            }
        double tlo = vmin + q[kCellRangeValues * i + 2] / vscale, thi = vmin + q[kCellRangeValues * i + 3] / vscale;
        EXPECT_LE(tlo, slo);
        EXPECT_GE(thi, shi);
        EXPECT_LT(slo - tlo, 2 / vscale);
        EXPECT_LT(thi - shi, 2 / vscale);
        EXPECT_GE(tlo, qlo);  // never wider than the range with slack
        EXPECT_LE(thi, qhi);
      }
}

// A range is visible when some value in it reads a table entry with non-zero opacity, the
// entry chosen as the shader does (nearest, with float rounding either way at a tie).
// The integer types fold in their own type: the same ranges as the float path (checked against a
// naive loop above) over the same values.
TEST(BrickData, CellRangesOfIntegerTypesEqualThoseOfTheSameValuesAsFloats) {
  const int b = 32, S = b + 2 * int(gpu::GHOST), cb = b / int(gpu::CELL);
  const size_t n = size_t(S) * S * S, nq = kCellRangeValues * size_t(cb) * cb * cb;
  std::mt19937 rng(11);
  std::vector<uint8_t> u8(n);
  std::vector<int16_t> i16(n);
  std::vector<float> f8(n), f16(n);
  for (size_t k = 0; k < n; ++k) {
    u8[k] = uint8_t(rng() % 256), f8[k] = u8[k];
    i16[k] = int16_t(int(rng() % 65536) - 32768), f16[k] = i16[k];
  }
  std::vector<uint16_t> a(nq), e(nq);
  cell_ranges(DType::U8, u8.data(), S, cb, 0.0, 65535.0 / 255.0, a.data());
  cell_ranges(DType::F32, f8.data(), S, cb, 0.0, 65535.0 / 255.0, e.data());
  EXPECT_EQ(a, e);
  cell_ranges(DType::I16, i16.data(), S, cb, -32768.0, 1.0, a.data());
  cell_ranges(DType::F32, f16.data(), S, cb, -32768.0, 1.0, e.data());
  EXPECT_EQ(a, e);
}

TEST(Classify, VisibleExactlyWhereTheBakedTableHasOpacity) {
  TransferFunction tf;
  tf.colors = {{0.0, 1, 1, 1}, {1.0, 1, 1, 1}};
  tf.opacity = {{0.0, 0.0}, {0.3, 0.0}, {0.31, 0.5}, {0.6, 0.5}, {0.61, 0.0}, {1.0, 0.0}};
  Classify c;
  c.set(tf, {0.0, 200.0});
  auto baked = tf.bake(int(gpu::TF_ENTRIES));
  auto naive = [&](double vmin, double vmax) {
    for (int k = 0; k <= 2000; ++k) {
      double v = vmin + (vmax - vmin) * k / 2000.0;
      double x = std::clamp(v / 200.0, 0.0, 1.0) * (gpu::TF_ENTRIES - 1);
      for (double e : {std::floor(x), std::ceil(x)})
        if (baked[size_t(e)][3] > 0) return true;
    }
    return false;
  };
  std::mt19937 rng(11);
  int vis = 0;
  for (int t = 0; t < 3000; ++t) {
    double a = std::uniform_real_distribution<double>(-20, 220)(rng);
    double w = std::uniform_real_distribution<double>(0, t % 3 == 0 ? 60 : 4)(rng);
    bool want = naive(a, a + w);
    bool got = c.visible(a, a + w);
    vis += got;
    if (want) ASSERT_TRUE(got) << "[" << a << ", " << a + w << "] has opacity";  // never leap the visible
    // Conservative by at most the 1e-3-entry margin: far from the edges the two agree.
    double e0 = 0.3 * 200, e1 = 0.61 * 200, margin = 200.0 / 4095 * 1.01;
    bool near_edge = std::abs(a - e0) < margin || std::abs(a + w - e0) < margin || std::abs(a - e1) < margin ||
                     std::abs(a + w - e1) < margin;
    if (!near_edge) ASSERT_EQ(got, want) << "[" << a << ", " << a + w << "]";
  }
  EXPECT_GT(vis, 100);
  EXPECT_TRUE(c.empty(0, 50));
  EXPECT_TRUE(c.empty(130, 200));
}

// MIP shows a(m) of the largest value m: a range can change the picture only if some value at or
// below its top has opacity (MinIP: at or above its bottom). Against a scan of the table.
TEST(Classify, MipAndMinipRangesByTheOpacityBelowAndAbove) {
  TransferFunction tf;
  tf.colors = {{0.0, 1, 1, 1}, {1.0, 1, 1, 1}};
  tf.opacity = {{0.0, 0.0}, {0.3, 0.0}, {0.31, 0.5}, {0.6, 0.5}, {0.61, 0.0}, {1.0, 0.0}};
  auto baked = tf.bake(int(gpu::TF_ENTRIES));
  auto any_opacity = [&](double s0, double s1) {  // entries [s0, s1] of the table, s in [0, 1]
    for (size_t e = size_t(std::floor(s0 * (gpu::TF_ENTRIES - 1))); e <= size_t(std::ceil(s1 * (gpu::TF_ENTRIES - 1))); ++e)
      if (baked[e][3] > 0) return true;
    return false;
  };
  Classify mip, minip;
  mip.set(tf, {0.0, 200.0});
  minip.set(tf, {0.0, 200.0});
  mip.set_rule(Classify::Rule::Max);
  minip.set_rule(Classify::Rule::Min);
  std::mt19937 rng(5);
  int vis_mip = 0, vis_minip = 0;
  for (int t = 0; t < 2000; ++t) {
    double a = std::uniform_real_distribution<double>(-20, 220)(rng);
    double b = a + std::uniform_real_distribution<double>(0, 10)(rng);
    double sa = std::clamp(a / 200.0, 0.0, 1.0), sb = std::clamp(b / 200.0, 0.0, 1.0);
    if (any_opacity(0.0, sb)) ASSERT_TRUE(mip.visible(a, b)) << "MIP [" << a << ", " << b << "]";
    if (any_opacity(sa, 1.0)) ASSERT_TRUE(minip.visible(a, b)) << "MinIP [" << a << ", " << b << "]";
    vis_mip += mip.visible(a, b);
    vis_minip += minip.visible(a, b);
  }
  // Below the ramp's start nothing shows under MIP; above its end nothing under MinIP.
  EXPECT_TRUE(mip.empty(0, 55));
  EXPECT_TRUE(mip.visible(130, 200));  // [130, 200] passes no opacity, but values below it do
  EXPECT_TRUE(minip.empty(130, 200));
  EXPECT_TRUE(minip.visible(0, 55));
  EXPECT_GT(vis_mip, 500);
  EXPECT_GT(vis_minip, 500);
}

}  // namespace
}  // namespace gridleap
