// Cell radii against a naive search over every pair of cells: the radius must be the Chebyshev
// distance to the nearest visible cell, so that the cube a ray leaps holds no visible cell.
#include "render/empty_radius.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>

using namespace gridleap;

namespace {

std::vector<uint8_t> naive(const std::vector<uint8_t>& vis, int n, uint8_t cap) {
  std::vector<uint8_t> out(vis.size(), cap);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        int best = cap;
        for (int c = 0; c < n * n * n; ++c) {
          if (!vis[size_t(c)]) continue;
          int cx = c % n, cy = (c / n) % n, cz = c / (n * n);
          best = std::min(best, std::max({std::abs(cx - x), std::abs(cy - y), std::abs(cz - z)}));
        }
        out[size_t(x + n * (y + n * z))] = uint8_t(best);
      }
  return out;
}

TEST(EmptyRadius, IsTheChebyshevDistanceToTheNearestVisibleCell) {
  std::mt19937 rng(7);
  for (int n : {1, 2, 4, 8, 16}) {
    for (double density : {0.0, 0.01, 0.1, 0.5}) {
      std::vector<uint8_t> vis(size_t(n) * n * n);
      std::bernoulli_distribution on(density);
      for (auto& v : vis) v = on(rng);
      for (uint8_t cap : {uint8_t(3), uint8_t(15)})
        EXPECT_EQ(empty_radius(vis, n, cap), naive(vis, n, cap)) << "n " << n << " density " << density << " cap "
                                                                  << int(cap);
    }
  }
}

TEST(EmptyRadius, NoVisibleCellInsideTheLeaptCube) {
  const int n = 8;
  std::vector<uint8_t> vis(size_t(n) * n * n, 0);
  vis[size_t(5 + n * (2 + n * 6))] = 1;
  auto r = empty_radius(vis, n, 15);
  for (int c = 0; c < n * n * n; ++c) {
    int x = c % n, y = (c / n) % n, z = c / (n * n);
    int rad = r[size_t(c)];
    if (rad == 0) continue;
    for (int dz = -(rad - 1); dz <= rad - 1; ++dz)
      for (int dy = -(rad - 1); dy <= rad - 1; ++dy)
        for (int dx = -(rad - 1); dx <= rad - 1; ++dx) {
          int xx = x + dx, yy = y + dy, zz = z + dz;
          if (xx < 0 || yy < 0 || zz < 0 || xx >= n || yy >= n || zz >= n) continue;
          ASSERT_FALSE(vis[size_t(xx + n * (yy + n * zz))]) << "cell " << c << " radius " << rad;
        }
  }
  EXPECT_EQ(r[size_t(5 + n * (2 + n * 6))], 0);
  EXPECT_EQ(r[0], 6);  // (0, 0, 0) to (5, 2, 6): max(5, 2, 6)
}

}  // namespace
