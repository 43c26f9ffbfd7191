// The cells' words of a pool slot against naive expectations: empty radii as Chebyshev
// distances to the visible cells, MIP and MinIP extremes decoded as the shader decodes them
// (shaders/raycast_body.glsl) bounding each cell's true extreme by the nearest step. No GPU.
#include "render/cell_words.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>

#include "gridleap_shared.h"
#include "render/brick_data.h"

namespace gridleap {
namespace {

constexpr uint32_t kMax = gpu::CELL_RADIUS_MAX;
const std::array<double, 2> kRange = {0.0, 200.0};

// Opacity over [lo, hi] of the TF's normalised range [0, 1] (of the values [0, 200]), 0 elsewhere.
Classify band(double lo, double hi, Classify::Rule rule = Classify::Rule::Opacity) {
  TransferFunction tf;
  tf.colors = {{0.0, 1, 1, 1}, {1.0, 1, 1, 1}};
  tf.opacity = {{0.0, 0.0}, {lo - 0.01, 0.0}, {lo, 1.0}, {hi, 1.0}, {std::min(hi + 0.01, 1.0), 0.0}, {1.0, 0.0}};
  if (hi >= 1.0) tf.opacity = {{0.0, 0.0}, {lo - 0.01, 0.0}, {lo, 1.0}, {1.0, 1.0}};
  Classify c;
  c.set(tf, kRange);
  c.set_rule(rule);
  return c;
}

uint16_t quantise(const CellWords& cw, double v) { return uint16_t(std::lround((v - cw.q_min()) * cw.q_scale())); }
double value(const CellWords& cw, uint16_t q) { return cw.q_min() + q / cw.q_scale(); }

// Cell c's 4-bit field of a slot's words.
uint32_t field(const std::vector<uint32_t>& w, size_t c) {
  constexpr size_t per_word = 32 / gpu::CELL_BITS;
  return (w[c / per_word] >> (gpu::CELL_BITS * (c % per_word))) & kMax;
}

TEST(CellWords, SizesFollowTheBrick) {
  CellWords cw(32, kRange);
  EXPECT_EQ(cw.per_axis(), 8);
  EXPECT_EQ(cw.cells(), 512u);
  EXPECT_EQ(cw.words(), 512u * 4 / 32 + 1);
}

TEST(CellWords, WithoutATfEveryCellIsVisible) {
  CellWords cw(32, kRange);
  std::vector<uint16_t> q(cw.cells() * kCellRangeValues, 0);
  std::vector<uint32_t> w(cw.words(), 0xFFFFFFFFu);
  cw.write(q.data(), nullptr, Mode::Dvr, w.data());
  EXPECT_EQ(w, std::vector<uint32_t>(cw.words(), 0u));
}

TEST(CellWords, EmptyRadiusIsTheDistanceToTheNearestVisibleCell) {
  CellWords cw(64, kRange);  // 16 cells an axis: far cells reach the cap
  const int n = cw.per_axis();
  Classify cls = band(0.5, 1.0);
  // Two visible cells (values 150-160), the others 0-10.
  std::vector<std::array<int, 3>> seen = {{0, 0, 0}, {9, 3, 12}};
  std::vector<uint16_t> q(cw.cells() * kCellRangeValues);
  for (size_t c = 0; c < cw.cells(); ++c) {
    std::array<int, 3> p = {int(c % n), int(c / n % n), int(c / (n * n))};
    bool vis = std::find(seen.begin(), seen.end(), p) != seen.end();
    uint16_t lo = quantise(cw, vis ? 150 : 0), hi = quantise(cw, vis ? 160 : 10);
    q[kCellRangeValues * c] = q[kCellRangeValues * c + 2] = lo;
    q[kCellRangeValues * c + 1] = q[kCellRangeValues * c + 3] = hi;
  }
  std::vector<uint32_t> w(cw.words());
  cw.write(q.data(), &cls, Mode::Dvr, w.data());
  std::vector<uint8_t> vis(cw.cells());
  cw.visible(w.data(), Mode::Dvr, vis);
  for (size_t c = 0; c < cw.cells(); ++c) {
    std::array<int, 3> p = {int(c % n), int(c / n % n), int(c / (n * n))};
    int d = 1 << 20;
    for (auto& s : seen)
      d = std::min(d, std::max({std::abs(p[0] - s[0]), std::abs(p[1] - s[1]), std::abs(p[2] - s[2])}));
    ASSERT_EQ(field(w, c), uint32_t(std::min(d, int(kMax)))) << "cell " << c;
    ASSERT_EQ(vis[c] != 0, d == 0) << "cell " << c;
  }
}

TEST(CellWords, WithNoVisibleCellEveryRadiusIsTheCap) {
  CellWords cw(32, kRange);
  Classify cls = band(0.5, 1.0);
  std::vector<uint16_t> q(cw.cells() * kCellRangeValues);
  for (size_t c = 0; c < cw.cells(); ++c) {
    q[kCellRangeValues * c] = q[kCellRangeValues * c + 2] = quantise(cw, 0);
    q[kCellRangeValues * c + 1] = q[kCellRangeValues * c + 3] = quantise(cw, 10);
  }
  std::vector<uint32_t> w(cw.words());
  cw.write(q.data(), &cls, Mode::Iso, w.data());  // iso reads radii as emission-absorption does
  for (size_t c = 0; c < cw.cells(); ++c) ASSERT_EQ(field(w, c), kMax) << "cell " << c;
  EXPECT_EQ(w.back(), 0u);  // no span word outside MIP and MinIP
}

// MIP (MinIP): a visible cell's quantised extreme, decoded as the shader does (steps on a
// square of the slot's span), is at or above (below) the normalised extreme of its values, and
// the next step down (up) is not; the cells the mode's rule makes invisible hold the end value.
void check_extremes(bool mip) {
  CellWords cw(32, kRange);
  Classify cls = mip ? band(0.55, 1.0, Classify::Rule::Max) : band(0.3, 0.6, Classify::Rule::Min);
  std::mt19937 rng(mip ? 7 : 8);
  std::uniform_real_distribution<double> u(0.0, 200.0);
  std::vector<uint16_t> q(cw.cells() * kCellRangeValues);
  for (size_t c = 0; c < cw.cells(); ++c) {
    double a = u(rng), b = u(rng);
    uint16_t lo = quantise(cw, std::min(a, b)), hi = quantise(cw, std::max(a, b));
    q[kCellRangeValues * c] = lo > 100 ? lo - 100 : 0;  // the sampled range's slack: not read here
    q[kCellRangeValues * c + 1] = hi < 65435 ? hi + 100 : 65535;
    q[kCellRangeValues * c + 2] = lo;
    q[kCellRangeValues * c + 3] = hi;
  }
  std::vector<uint32_t> w(cw.words());
  cw.write(q.data(), &cls, mip ? Mode::Mip : Mode::Minip, w.data());
  double span_lo = (w.back() & 0xFFFFu) / 65535.0, span_hi = (w.back() >> 16) / 65535.0;
  auto decode = [&](uint32_t r) {  // shaders/raycast_body.glsl
    double x = double(mip ? kMax - r : r) / double(kMax - 1);
    return mip ? span_hi - (span_hi - span_lo) * x * x : span_lo + (span_hi - span_lo) * x * x;
  };
  std::vector<uint8_t> vis(cw.cells());
  cw.visible(w.data(), mip ? Mode::Mip : Mode::Minip, vis);
  int shown = 0;
  for (size_t c = 0; c < cw.cells(); ++c) {
    double vlo = value(cw, q[kCellRangeValues * c + 2]), vhi = value(cw, q[kCellRangeValues * c + 3]);
    bool visible = cls.visible(vlo, vhi);
    uint32_t r = field(w, c);
    ASSERT_EQ(vis[c] != 0, visible) << "cell " << c;
    if (!visible) {
      ASSERT_EQ(r, mip ? 0u : kMax) << "cell " << c;
      continue;
    }
    ++shown;
    double truth = cls.normalised(mip ? vhi : vlo);
    double got = decode(r);
    if (mip) {
      ASSERT_GE(got, truth - 1e-6) << "cell " << c;
      if (r > 1) {
        ASSERT_LT(decode(r - 1), truth + 1e-6) << "cell " << c;
      }
    } else {
      ASSERT_LE(got, truth + 1e-6) << "cell " << c;
      if (r + 1 < kMax) {
        ASSERT_GT(decode(r + 1), truth - 1e-6) << "cell " << c;
      }
    }
  }
  EXPECT_GT(shown, 50);
  EXPECT_LT(shown, int(cw.cells()) - 50);
}

TEST(CellWords, MipExtremesBoundEachCellsLargestValue) { check_extremes(true); }
TEST(CellWords, MinipExtremesBoundEachCellsSmallestValue) { check_extremes(false); }

}  // namespace
}  // namespace gridleap
