#include "store/importer.h"
#include "store/store.h"
#include <atomic>
#include <thread>

#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

// Render brick (bx, by, bz) of edge b with g ghosts, clamped to the level, straight from the array.
std::vector<uint8_t> expected_brick(const Vol& l, const Dims3& brick, int b, int g) {
  int64_t len = b + 2 * g;
  std::vector<uint8_t> out(size_t(len * len * len) * l.vs());
  size_t o = 0;
  for (int64_t k = 0; k < len; ++k)
    for (int64_t j = 0; j < len; ++j)
      for (int64_t i = 0; i < len; ++i, ++o) {
        int64_t x = std::clamp(brick[0] * b - g + i, int64_t(0), l.dims[0] - 1);
        int64_t y = std::clamp(brick[1] * b - g + j, int64_t(0), l.dims[1] - 1);
        int64_t z = std::clamp(brick[2] * b - g + k, int64_t(0), l.dims[2] - 1);
        std::memcpy(&out[o * l.vs()], &l.data[size_t((z * l.dims[1] + y) * l.dims[0] + x) * l.vs()], l.vs());
      }
  return out;
}

void check_rebrick(DType t, Dims3 dims, int64_t B, int64_t G, const std::vector<int>& bs,
                   const std::vector<int>& gs, unsigned seed) {
  TempDir dir;
  Vol v = random_volume(t, dims, seed);
  MemReader reader(v);
  ImportOptions o;
  o.brick = B;
  o.ghost = G;
  o.progress = false;
  o.threads = 2;
  std::string path = dir.file("rb.glstore");
  import_volume(reader, o, path);
  auto src = open_source(path, 32 << 20);
  auto levels = naive_levels(v, {1, 1, 1}, B);
  ASSERT_EQ(src->info().levels.size(), levels.size());
  for (size_t L = 0; L < levels.size(); ++L)
    for (int b : bs)
      for (int g : gs) {
        Dims3 grid = brick_grid(levels[L].dims, b);
        int64_t len = b + 2 * g;
        std::vector<uint8_t> got(size_t(len * len * len) * v.vs());
        for (int64_t z = 0; z < grid[2]; ++z)
          for (int64_t y = 0; y < grid[1]; ++y)
            for (int64_t x = 0; x < grid[0]; ++x) {
              src->read_brick(int(L), {x, y, z}, b, g, got.data());
              auto exp = expected_brick(levels[L], {x, y, z}, b, g);
              ASSERT_EQ(got, exp) << "level " << L << " brick " << x << "," << y << "," << z << " b=" << b
                                  << " g=" << g;
              auto r = src->brick_range(int(L), {x, y, z}, b, g);
              ASSERT_TRUE(r.has_value());
              double lo = 1e300, hi = -1e300;
              for (size_t i = 0; i < size_t(len * len * len); ++i) {
                lo = std::min(lo, load_voxel(got.data(), t, i));
                hi = std::max(hi, load_voxel(got.data(), t, i));
              }
              ASSERT_LE((*r)[0], lo);
              ASSERT_GE((*r)[1], hi);
            }
      }
}

}  // namespace

TEST(Rebrick, SmallBricksFromDiskBricks64) {
  check_rebrick(DType::U16, {100, 70, 66}, 64, 1, {16, 32}, {0, 1, 2}, 3);
}

TEST(Rebrick, SmallBricksFromDiskBricks128) {
  check_rebrick(DType::U8, {160, 136, 40}, 128, 2, {16, 32}, {1, 3}, 4);
}

TEST(Rebrick, RenderBrickEqualsOrExceedsDiskBrickSize) {
  check_rebrick(DType::F32, {70, 40, 66}, 32, 1, {32, 64}, {0, 2}, 5);
}

TEST(Rebrick, ConcurrentReadsThroughATinyCache) {
  TempDir dir;
  Vol v = random_volume(DType::I16, {90, 70, 50}, 8);
  MemReader reader(v);
  ImportOptions o;
  o.brick = 32;
  o.progress = false;
  import_volume(reader, o, dir.file("c.glstore"));
  // Room for about three decoded disk bricks: most reads miss and evict.
  auto src = open_source(dir.file("c.glstore"), 3 * 34 * 34 * 34 * 2);
  const int b = 16, g = 1, len = b + 2 * g;
  Dims3 grid = brick_grid(v.dims, b);
  std::vector<std::thread> ts;
  std::atomic<int> bad{0};
  for (int t = 0; t < 4; ++t)
    ts.emplace_back([&, t] {
      std::vector<uint8_t> got(size_t(len * len * len) * 2);
      for (int64_t i = t; i < grid[0] * grid[1] * grid[2]; i += 2) {
        Dims3 br{i % grid[0], (i / grid[0]) % grid[1], i / (grid[0] * grid[1])};
        src->read_brick(0, br, b, g, got.data());
        if (got != expected_brick(v, br, b, g)) ++bad;
      }
    });
  for (auto& t : ts) t.join();
  EXPECT_EQ(bad.load(), 0);
  CacheStats s = src->cache_stats();
  EXPECT_LE(s.bytes, s.capacity);
  EXPECT_GT(s.evictions, 0u);
  EXPECT_GT(s.misses, 0u);
  EXPECT_GT(s.hits, 0u);
  EXPECT_GT(s.io_ms + s.decompress_ms, 0.0);
}

TEST(Rebrick, BadRequestsAreUsageErrors) {
  TempDir dir;
  Vol v = random_volume(DType::U8, {40, 40, 40}, 6);
  MemReader reader(v);
  ImportOptions o;
  o.brick = 32;
  o.progress = false;
  import_volume(reader, o, dir.file("b.glstore"));
  auto src = open_source(dir.file("b.glstore"));
  std::vector<uint8_t> buf(70 * 70 * 70);
  EXPECT_THROW(src->read_brick(0, {0, 0, 0}, 0, 1, buf.data()), UsageError);   // no brick size
  EXPECT_THROW(src->read_brick(0, {3, 0, 0}, 16, 1, buf.data()), UsageError);  // outside the grid
  EXPECT_THROW(src->read_brick(9, {0, 0, 0}, 16, 1, buf.data()), UsageError);  // no such level
  EXPECT_THROW(src->read_box(0, {0, 0, 0}, {41, 1, 1}, buf.data()), UsageError);
  EXPECT_THROW(src->read_box(0, {5, 0, 0}, {5, 1, 1}, buf.data()), UsageError);
}
