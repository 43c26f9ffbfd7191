#include <algorithm>
#include <cmath>

#include "store/brick_source.h"
#include "store/importer.h"
#include "store/procedural.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

const double kPi = std::acos(-1.0);

// Marschner-Lobb as the 1994 paper writes it: fM = 6, alpha = 1/4, on [-1, 1]^3.
double ml(double x, double y, double z) {
  double r = std::hypot(x, y);
  return (1 - std::sin(kPi * z / 2) + 0.25 * (1 + std::cos(2 * kPi * 6 * std::cos(kPi * r / 2)))) / 2.5;
}

// The power-8 Mandelbulb in spherical coordinates (y the polar axis), escape radius 2,
// 10 iterations, on [-1.2, 1.2]^3: 255 inside, 0 where it escapes within one iteration, else
// 255 * (iterations before escape - 1) / 10.
int bulb(double px, double py, double pz) {
  double x = px, y = py, z = pz;
  int it = 0;
  for (; it < 10; ++it) {
    double r = std::sqrt(x * x + y * y + z * z);
    if (r * r > 4) break;
    double theta = r > 0 ? 8 * std::acos(y / r) : 0, phi = 8 * std::atan2(x, z);
    double r8 = std::pow(r, 8);
    x = px + r8 * std::sin(theta) * std::sin(phi);
    y = py + r8 * std::cos(theta);
    z = pz + r8 * std::sin(theta) * std::cos(phi);
  }
  return it >= 10 ? 255 : it <= 1 ? 0 : (it - 1) * 255 / 10;
}

double centre(int64_t i, int64_t n, double extent) { return ((i + 0.5) / double(n) * 2 - 1) * extent; }

// Level L of a source as a test volume.
Vol level_of(BrickSource& src, int L) {
  Vol v;
  v.dims = src.info().levels[size_t(L)].dims;
  v.dtype = src.info().dtype;
  v.data.resize(v.count() * v.vs());
  src.read_box(L, {0, 0, 0}, v.dims, v.data.data());
  return v;
}

double psnr(const Vol& a, const Vol& b, double peak) {
  double se = 0;
  for (int64_t z = 0; z < a.dims[2]; ++z)
    for (int64_t y = 0; y < a.dims[1]; ++y)
      for (int64_t x = 0; x < a.dims[0]; ++x) se += std::pow(a.at(x, y, z) - b.at(x, y, z), 2);
  double mse = se / double(a.count());
  return mse == 0 ? INFINITY : 10 * std::log10(peak * peak / mse);
}

}  // namespace

TEST(Procedural, MarschnerLobbLevel0SamplesTheFieldAtVoxelCentres) {
  auto src = open_source("procedural:marschner-lobb?size=100");
  const SourceInfo& info = src->info();
  EXPECT_EQ(info.id, "marschner-lobb");
  EXPECT_EQ(info.dtype, DType::F32);
  EXPECT_EQ(info.dims, (Dims3{100, 100, 100}));
  EXPECT_EQ(info.value_range, (std::array<double, 2>{0, 1}));
  ASSERT_EQ(info.levels.size(), 2u);  // 100 -> 50 fits a 64 brick
  EXPECT_EQ(info.levels[1].dims, (Dims3{50, 50, 50}));
  {  // level 0; the coarse levels are means (CoarseLevelsAreTheMeansOfTheirChildren)
    const size_t L = 0;
    Dims3 n = info.levels[L].dims;
    std::vector<float> got(size_t(n[0] * n[1] * n[2]));
    src->read_box(int(L), {0, 0, 0}, n, got.data());
    size_t o = 0;
    for (int64_t z = 0; z < n[2]; ++z)
      for (int64_t y = 0; y < n[1]; ++y)
        for (int64_t x = 0; x < n[0]; ++x, ++o)
          ASSERT_NEAR(got[o], ml(centre(x, n[0], 1), centre(y, n[1], 1), centre(z, n[2], 1)), 1e-6)
              << "level " << L << " voxel " << x << "," << y << "," << z;
  }
  EXPECT_FALSE(src->brick_range(0, {0, 0, 0}, 32, 1).has_value());
}

TEST(Procedural, MandelbulbMatchesTheSphericalFormula) {
  auto src = open_source("procedural:mandelbulb?size=96&brick=32");
  const SourceInfo& info = src->info();
  EXPECT_EQ(info.id, "mandelbulb");
  EXPECT_EQ(info.dtype, DType::U8);
  EXPECT_EQ(info.value_range, (std::array<double, 2>{0, 255}));
  ASSERT_EQ(info.levels.size(), 3u);  // 96, 48, 24
  size_t total = 0, differ = 0, inside = 0, empty = 0;
  {  // level 0; the coarse levels are means (CoarseLevelsAreTheMeansOfTheirChildren)
    const size_t L = 0;
    Dims3 n = info.levels[L].dims;
    std::vector<uint8_t> got(size_t(n[0] * n[1] * n[2]));
    src->read_box(int(L), {0, 0, 0}, n, got.data());
    size_t o = 0;
    for (int64_t z = 0; z < n[2]; ++z)
      for (int64_t y = 0; y < n[1]; ++y)
        for (int64_t x = 0; x < n[0]; ++x, ++o) {
          int e = bulb(centre(x, n[0], 1.2), centre(y, n[1], 1.2), centre(z, n[2], 1.2));
          ++total;
          differ += got[o] != e;
          inside += got[o] == 255;
          empty += got[o] == 0;
        }
  }
  // Rounding differs between the two forms only where an orbit grazes the escape radius.
  EXPECT_LT(double(differ) / total, 0.002) << differ << " of " << total;
  EXPECT_GT(double(inside) / total, 0.05);  // the bulb fills a good part of the box
  EXPECT_LT(double(inside) / total, 0.6);
  EXPECT_GT(double(empty) / total, 0.3);  // empty space around it
}

// Rendering model section 2: a coarse voxel is the mean of its children. Against the pyramid the
// importer builds from the same field's level 0, and the model's naive one-voxel-at-a-time
// definition: exactly up to kProceduralSupersampleLevels, coarser levels (the field sampled that
// many levels finer) within a PSNR that point sampling the voxel centres does not reach.
TEST(Procedural, CoarseLevelsAreTheMeansOfTheirChildren) {
  struct Case {
    const char* spec;
    double peak, extent;
  };
  for (const Case& c : {Case{"procedural:mandelbulb?size=100&brick=16", 255, 1.2},
                        Case{"procedural:marschner-lobb?size=100&brick=16", 1, 1}}) {
    SCOPED_TRACE(c.spec);
    auto src = open_source(c.spec);
    const SourceInfo& info = src->info();
    ASSERT_EQ(info.levels.size(), 4u);  // 100, 50, 25, 13
    Vol l0 = level_of(*src, 0);
    std::vector<Vol> naive = naive_levels(l0, info.spacing, 16);
    TempDir tmp;
    MemReader reader(l0);
    ImportOptions io;
    io.brick = 16;
    io.progress = false;
    import_volume(reader, io, tmp.file("same.glstore"));
    auto imported = open_source(tmp.file("same.glstore"), 64ull << 20);
    ASSERT_EQ(imported->info().levels.size(), info.levels.size());
    for (int L = 1; L < int(info.levels.size()); ++L) {
      Vol got = level_of(*src, L), store = level_of(*imported, L);
      ASSERT_EQ(0, std::memcmp(store.data.data(), naive[size_t(L)].data.data(), store.data.size()));
      Vol centres = got;
      size_t o = 0;
      for (int64_t z = 0; z < got.dims[2]; ++z)
        for (int64_t y = 0; y < got.dims[1]; ++y)
          for (int64_t x = 0; x < got.dims[0]; ++x, ++o) {
            double cx = centre(x, got.dims[0], c.extent), cy = centre(y, got.dims[1], c.extent),
                   cz = centre(z, got.dims[2], c.extent);
            store_value(centres, o, c.peak == 1 ? ml(cx, cy, cz) : bulb(cx, cy, cz));
          }
      double p = psnr(got, store, c.peak), p_centres = psnr(centres, store, c.peak);
      std::printf("%s level %d: PSNR %.1f dB against the imported pyramid (voxel centres: %.1f dB)\n",
                  c.spec, L, p, p_centres);
      if (L <= kProceduralSupersampleLevels) {
        EXPECT_EQ(0, std::memcmp(got.data.data(), store.data.data(), got.data.size())) << "level " << L;
      } else {
        EXPECT_GT(p, p_centres + 6) << "level " << L;
        EXPECT_GT(p, 30) << "level " << L;
      }
    }
  }
}

TEST(Procedural, RenderBricksAreClampedBoxes) {
  for (const char* spec : {"procedural:mandelbulb?size=80", "procedural:marschner-lobb?size=70"}) {
    auto src = open_source(spec);
    const SourceInfo& info = src->info();
    size_t vs = dtype_size(info.dtype);
    for (int L = 0; L < 2; ++L) {
    Dims3 n = info.levels[size_t(L)].dims;
    std::vector<uint8_t> all(size_t(n[0] * n[1] * n[2]) * vs);
    src->read_box(L, {0, 0, 0}, n, all.data());
    const int b = L == 0 ? 32 : 16, g = 2, len = b + 2 * g;
    std::vector<uint8_t> got(size_t(len * len * len) * vs);
    Dims3 grid = brick_grid(n, b);
    for (int64_t bz = 0; bz < grid[2]; ++bz)
      for (int64_t by = 0; by < grid[1]; ++by)
        for (int64_t bx = 0; bx < grid[0]; ++bx) {
          src->read_brick(L, {bx, by, bz}, b, g, got.data());
          size_t o = 0;
          for (int64_t k = 0; k < len; ++k)
            for (int64_t j = 0; j < len; ++j)
              for (int64_t i = 0; i < len; ++i, ++o) {
                int64_t x = std::clamp(bx * b - g + i, int64_t(0), n[0] - 1);
                int64_t y = std::clamp(by * b - g + j, int64_t(0), n[1] - 1);
                int64_t z = std::clamp(bz * b - g + k, int64_t(0), n[2] - 1);
                ASSERT_EQ(0, std::memcmp(&got[o * vs], &all[size_t((z * n[1] + y) * n[0] + x) * vs], vs))
                    << "level " << L;
              }
        }
    }
  }
}

TEST(Procedural, MandelbulbRangesKnownWithoutReadingHoldTheBricksValues) {
  // A range given without reading must hold every voxel the brick reads (ghosts included), on
  // level 0 and on level 1, built from finer samples; most of the empty bricks around the bulb
  // get one. (Level 2 has 3^3 bricks, each reaching within |p| < 1.17.)
  auto src = open_source("procedural:mandelbulb?size=192&brick=16");
  const SourceInfo& info = src->info();
  const int b = 16, g = 2, len = b + 2 * g;
  std::vector<uint8_t> got(size_t(len * len * len));
  for (int L = 0; L < 2; ++L) {
    Dims3 grid = brick_grid(info.levels[size_t(L)].dims, b);
    int known = 0, zero = 0;
    for (int64_t bz = 0; bz < grid[2]; ++bz)
      for (int64_t by = 0; by < grid[1]; ++by)
        for (int64_t bx = 0; bx < grid[0]; ++bx) {
          auto r = src->brick_range(L, {bx, by, bz}, b, g);
          src->read_brick(L, {bx, by, bz}, b, g, got.data());
          auto [lo, hi] = std::minmax_element(got.begin(), got.end());
          zero += *hi == 0;
          if (!r) continue;
          ++known;
          EXPECT_LE((*r)[0], *lo) << "level " << L << " brick " << bx << "," << by << "," << bz;
          EXPECT_GE((*r)[1], *hi) << "level " << L << " brick " << bx << "," << by << "," << bz;
        }
    EXPECT_GT(known, 0) << "level " << L;
    if (L == 0) {
      EXPECT_GT(2 * known, zero);  // most of the all-zero bricks are known
    }
  }
  EXPECT_FALSE(open_source("procedural:marschner-lobb?size=64")->brick_range(0, {0, 0, 0}, 16, 2));
}

TEST(Procedural, HugeSizesNeedNoStorage) {
  auto src = open_source("procedural:mandelbulb?size=16384");
  const SourceInfo& info = src->info();
  EXPECT_EQ(info.dims, (Dims3{16384, 16384, 16384}));
  EXPECT_EQ(info.levels.size(), 9u);  // 16384 ... 64
  EXPECT_EQ(info.levels.back().dims, (Dims3{64, 64, 64}));
  std::vector<uint8_t> buf(34 * 34 * 34);
  src->read_brick(0, {256, 256, 256}, 32, 1, buf.data());  // the centre: inside the bulb
  EXPECT_EQ(buf[size_t((17 * 34 + 17) * 34 + 17)], 255);
}

TEST(Procedural, MalformedSpecsAreUsageErrors) {
  EXPECT_THROW(open_source("procedural:julia?size=10"), UsageError);
  EXPECT_THROW(open_source("procedural:mandelbulb?size=abc"), UsageError);
  EXPECT_THROW(open_source("procedural:mandelbulb?size=0"), UsageError);
  EXPECT_THROW(open_source("procedural:mandelbulb?colour=red"), UsageError);
  EXPECT_THROW(open_source("procedural:mandelbulb?brick=24"), UsageError);
  auto src = open_source("procedural:marschner-lobb?size=40");
  std::vector<float> buf(10);
  EXPECT_THROW(src->read_box(0, {0, 0, 0}, {41, 1, 1}, buf.data()), UsageError);
  EXPECT_THROW(src->read_box(2, {0, 0, 0}, {1, 1, 1}, buf.data()), UsageError);
}
