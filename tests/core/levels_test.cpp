#include "core/levels.h"

#include <gtest/gtest.h>

using namespace gridleap;

TEST(Levels, IsotropicCubeHalvesEveryAxisUntilOneBrick) {
  auto l = compute_levels({256, 256, 256}, {1, 1, 1}, 64);
  ASSERT_EQ(l.size(), 3u);
  EXPECT_EQ(l[1].dims, (Dims3{128, 128, 128}));
  EXPECT_EQ(l[2].dims, (Dims3{64, 64, 64}));
}

TEST(Levels, OddEdgesRoundUp) {
  auto l = compute_levels({197, 233, 189}, {1, 1, 1}, 64);
  ASSERT_EQ(l.size(), 3u);
  EXPECT_EQ(l[1].dims, (Dims3{99, 117, 95}));
  EXPECT_EQ(l[2].dims, (Dims3{50, 59, 48}));
}

TEST(Levels, AnisotropicSpacingHalvesFineAxesFirst) {
  // z voxels are 4x larger: x and y halve twice before z halves.
  auto l = compute_levels({256, 256, 64}, {1, 1, 4}, 16);
  ASSERT_GE(l.size(), 4u);
  EXPECT_EQ(l[1].dims, (Dims3{128, 128, 64}));  // nominal z 4 >= 2*1: kept
  EXPECT_EQ(l[2].dims, (Dims3{64, 64, 64}));    // nominal xy 2, z 4 >= 2*2: kept
  EXPECT_EQ(l[3].dims, (Dims3{32, 32, 32}));    // xy 4, z 4: all halve
  EXPECT_EQ(l.back().dims, (Dims3{16, 16, 16}));
}

TEST(Levels, FlatAxisNeverHalves) {
  auto l = compute_levels({100, 40, 1}, {1, 1, 1}, 16);
  for (auto& d : l) EXPECT_EQ(d.dims[2], 1);
  EXPECT_LE(l.back().dims[0], 16);
  EXPECT_LE(l.back().dims[1], 16);
}
