// The background classifier against a naive loop over the same layout, ranges and TF: every
// brick of known range gets its word, coarsest level first; a restart or a stop leaves no word of
// the run before; a bounded wait returns while the thread is still going. No GPU.
#include "render/brick_classifier.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <future>
#include <map>

#include "gridleap_shared.h"

namespace gridleap {
namespace {

// 200 x 150 x 90 voxels in bricks of 16: five levels, 13 x 10 x 6 bricks at level 0.
PageLayout layout() { return PageLayout(compute_levels({200, 150, 90}, {1.0, 1.0, 1.0}, 16), 16); }

// A range per brick from a hash of its coordinates, in tens within [0, 200] (5 from every TF's
// ramp below, so the baked table's rounding cannot tip one); every fifth brick's range is
// unknown (a store's index that lacks it), except the coarsest level's first.
std::optional<std::array<double, 2>> range_of(int L, const Dims3& b) {
  uint64_t h = uint64_t(L) * 73856093u ^ uint64_t(b[0]) * 19349663u ^ uint64_t(b[1]) * 83492791u ^
               uint64_t(b[2]) * 2654435761u;
  h ^= h >> 13;
  if (h % 5 == 0 && !(L == 4 && b == Dims3{0, 0, 0})) return std::nullopt;
  double lo = 10.0 * double(h % 20), hi = std::min(200.0, lo + 10.0 * double((h >> 8) % 5));
  return std::array<double, 2>{lo, hi};
}

// Opacity only above `from` of [0, 200].
Classify above(double from) {
  TransferFunction tf;
  tf.colors = {{0.0, 1, 1, 1}, {1.0, 1, 1, 1}};
  double t = from / 200.0;
  tf.opacity = {{0.0, 0.0}, {t, 0.0}, {std::min(1.0, t + 0.01), 1.0}, {1.0, 1.0}};
  Classify c;
  c.set(tf, {0.0, 200.0});
  return c;
}

// What the classifier should yield, brick by brick.
std::map<uint32_t, uint32_t> naive(const PageLayout& pl, const Classify& cls) {
  std::map<uint32_t, uint32_t> out;
  for (int L = 0; L < pl.levels(); ++L) {
    const LevelLayout& l = pl.level(L);
    for (int64_t z = 0; z < l.grid[2]; ++z)
      for (int64_t y = 0; y < l.grid[1]; ++y)
        for (int64_t x = 0; x < l.grid[0]; ++x) {
          auto r = range_of(L, {x, y, z});
          if (!r) continue;
          bool visible = false;  // some value of the range has non-zero opacity
          for (double v = (*r)[0]; v <= (*r)[1] && !visible; v += 0.25)
            visible = cls.tf().opacity_at(cls.normalised(v)) > 0;
          out[pl.index(L, {x, y, z})] = visible ? (gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY) : gpu::PT_EMPTY;
        }
  }
  return out;
}

std::map<uint32_t, uint32_t> as_map(const BrickClassifier::Words& w) {
  std::map<uint32_t, uint32_t> out;
  for (auto [i, word] : w) EXPECT_TRUE(out.emplace(i, word).second) << "brick " << i << " twice";
  return out;
}

TEST(BrickClassifier, EveryBrickOfKnownRangeGetsTheNaiveWordCoarsestLevelFirst) {
  PageLayout pl = layout();
  ASSERT_EQ(pl.levels(), 5);
  Classify cls = above(125);
  BrickClassifier bc;
  ASSERT_TRUE(bc.start(pl, range_of, cls));
  ASSERT_TRUE(bc.wait(-1));
  BrickClassifier::Words w = bc.take();
  auto want = naive(pl, cls);
  size_t empty = 0;
  for (auto [i, word] : want) empty += word == gpu::PT_EMPTY;
  ASSERT_GT(empty, 0u);
  ASSERT_LT(empty, want.size());
  EXPECT_EQ(as_map(w), want);
  for (size_t k = 1; k < w.size(); ++k) {
    int La = 0, Lb = 0;
    Dims3 ba, bb;
    ASSERT_TRUE(pl.decode(w[k - 1].first, &La, &ba));
    ASSERT_TRUE(pl.decode(w[k].first, &Lb, &bb));
    ASSERT_GE(La, Lb) << "a finer level's brick before a coarser one's";
  }
  EXPECT_TRUE(bc.take().empty());
}

TEST(BrickClassifier, ARestartYieldsOnlyTheNewTFsWords) {
  PageLayout pl = layout();
  Classify a = above(25), b = above(175);
  BrickClassifier bc;
  ASSERT_TRUE(bc.start(pl, range_of, a));
  ASSERT_TRUE(bc.start(pl, range_of, b));
  ASSERT_TRUE(bc.wait(-1));
  EXPECT_EQ(as_map(bc.take()), naive(pl, b));
  ASSERT_NE(naive(pl, a), naive(pl, b));
}

TEST(BrickClassifier, ASourceWithoutKnownRangesGetsNoRun) {
  BrickClassifier bc;
  EXPECT_FALSE(bc.start(layout(), [](int, const Dims3&) { return std::optional<std::array<double, 2>>(); },
                        above(100)));
  EXPECT_TRUE(bc.wait(0));
  EXPECT_TRUE(bc.take().empty());
}

TEST(BrickClassifier, ABoundedWaitReturnsWhileTheRunGoesOnAndStopDropsItsWords) {
  PageLayout pl = layout();
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  // Level 1's bricks wait for the gate: the coarser levels' words are handed over before it.
  auto gated = [open](int L, const Dims3& b) {
    if (L == 1) open.wait();
    return range_of(L, b);
  };
  BrickClassifier bc;
  ASSERT_TRUE(bc.start(pl, gated, above(125)));
  EXPECT_FALSE(bc.wait(20));
  gate.set_value();
  bc.stop();
  EXPECT_TRUE(bc.wait(0));
  EXPECT_TRUE(bc.take().empty());
  // And it runs again after a stop.
  ASSERT_TRUE(bc.start(pl, range_of, above(125)));
  ASSERT_TRUE(bc.wait(-1));
  EXPECT_EQ(as_map(bc.take()), naive(pl, above(125)));
}

}  // namespace
}  // namespace gridleap
