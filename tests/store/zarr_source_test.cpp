// OME-Zarr read in place: images written by zarr-python and ome-zarr-py (tests/store/
// zarr_fixtures.py, run once per test binary) read back through open_source equal the arrays
// those libraries were given, render bricks equal naive clamped extraction, coarser levels
// built from a source's coarsest equal the model's definition, and bad inputs fail with a
// one-line error naming the file and field or chunk.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "store/brick_source.h"
#include "store/level_step.h"
#include "store/zarr_source.h"
#include "store_test_util.h"
#include "zarr_test_util.h"

namespace fs = std::filesystem;
using namespace gltest;

namespace {

// The fixtures, written once (a few seconds of zarr-python) into a folder named by a hash of
// the script, and shared by every test process that ctest starts: a process that finds the
// manifest uses it, others write into a folder of their own and rename it into place.
const fs::path& fixtures() {
  static fs::path dir = [] {
    const std::string script = std::string(GRIDLEAP_SOURCE_DIR) + "/tests/store/zarr_fixtures.py";
    std::ifstream in(script, std::ios::binary);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    uint64_t h = 1469598103934665603ull;
    for (unsigned char ch : text + test_python()) h = (h ^ ch) * 1099511628211ull;
    fs::path d = fs::temp_directory_path() / ("gridleap-zarr-fixtures-" + std::to_string(h));
    if (fs::exists(d / "manifest.json")) return d;
    fs::path mine = d.string() + "." + std::to_string(::getpid()) + ".partial";
    fs::remove_all(mine);
    std::string cmd = test_python() + " " + script + " " + mine.string() + " 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      ADD_FAILURE() << "zarr_fixtures.py failed (" << cmd << "); run deploy/install-python.sh";
      return mine;
    }
    std::error_code ec;
    fs::rename(mine, d, ec);
    if (ec) fs::remove_all(mine);  // another process was first
    // The manifest names the folder it was written in.
    return d;
  }();
  return dir;
}

std::string spec_of(const nlohmann::json& c) { return (fixtures() / c["spec"].get<std::string>()).string(); }

nlohmann::json manifest() {
  std::ifstream f(fixtures() / "manifest.json");
  return nlohmann::json::parse(f);
}

class Zarr : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(test_python())) GTEST_SKIP() << test_python() << " missing: run deploy/install-python.sh";
    m = manifest();
  }
  const nlohmann::json& find(const std::string& name) {
    for (auto& c : m["cases"])
      if (c["name"] == name) return c;
    ADD_FAILURE() << "no case " << name;
    static nlohmann::json none;
    return none;
  }
  Vol raw_level(const nlohmann::json& c, size_t L) {
    Vol v;
    v.dims = c["levels"][L]["dims"].get<Dims3>();
    v.dtype = parse_dtype(c["dtype"].get<std::string>());
    v.data.resize(v.count() * v.vs());
    std::ifstream f(fixtures() / c["levels"][L]["raw"].get<std::string>(), std::ios::binary);
    f.read(reinterpret_cast<char*>(v.data.data()), std::streamsize(v.data.size()));
    EXPECT_EQ(size_t(f.gcount()), v.data.size());
    return v;
  }
  static std::vector<uint8_t> whole_level(BrickSource& s, int L) {
    const Dims3& n = s.info().levels[L].dims;
    std::vector<uint8_t> out(size_t(n[0] * n[1] * n[2]) * dtype_size(s.info().dtype));
    s.read_box(L, {0, 0, 0}, n, out.data());
    return out;
  }
  nlohmann::json m;
};

TEST_F(Zarr, EveryLevelEqualsWhatZarrPythonWrote) {
  int checked = 0;
  for (auto& c : m["cases"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    auto src = open_source(spec_of(c), 64ull << 20);
    ASSERT_NE(dynamic_cast<ZarrSource*>(src.get()), nullptr);
    const SourceInfo& info = src->info();
    EXPECT_EQ(dtype_name(info.dtype), c["dtype"].get<std::string>());
    EXPECT_EQ(info.dims, c["levels"][0]["dims"].get<Dims3>());
    EXPECT_EQ(info.spacing, (c["spacing"].get<std::array<double, 3>>()));
    ASSERT_GE(info.levels.size(), c["levels"].size());
    for (size_t L = 0; L < c["levels"].size(); ++L) {
      Vol want = raw_level(c, L);
      ASSERT_EQ(info.levels[L].dims, want.dims);
      EXPECT_TRUE(whole_level(*src, int(L)) == want.data) << "level " << L;
      ++checked;
    }
    // Levels go on until every axis fits one brick.
    for (auto n : info.levels.back().dims) EXPECT_LE(n, kZarrBuiltLevelBrick);
  }
  EXPECT_GE(checked, 25);
}

TEST_F(Zarr, RenderBricksEqualNaiveClampedExtraction) {
  for (const char* name : {"v2_blosc_lz4", "v3_sharded", "v2_planes", "v3_transpose_be", "v2_tczyx"}) {
    SCOPED_TRACE(name);
    const auto& c = find(name);
    auto src = open_source(spec_of(c), 8ull << 20);
    Vol v = raw_level(c, 0);
    const size_t vs = v.vs();
    for (int b : {16, 32, 64})
      for (int g : {0, 2}) {
        const int64_t e = b + 2 * g;
        std::vector<uint8_t> got(size_t(e * e * e) * vs), want(got.size());
        Dims3 gr = brick_grid(v.dims, b);
        for (int64_t bz = 0; bz < gr[2]; ++bz)
          for (int64_t by = 0; by < gr[1]; ++by)
            for (int64_t bx = 0; bx < gr[0]; ++bx) {
              src->read_brick(0, {bx, by, bz}, b, g, got.data());
              size_t o = 0;
              for (int64_t k = 0; k < e; ++k)
                for (int64_t j = 0; j < e; ++j)
                  for (int64_t i = 0; i < e; ++i, ++o) {
                    int64_t x = std::clamp<int64_t>(bx * b - g + i, 0, v.dims[0] - 1);
                    int64_t y = std::clamp<int64_t>(by * b - g + j, 0, v.dims[1] - 1);
                    int64_t z = std::clamp<int64_t>(bz * b - g + k, 0, v.dims[2] - 1);
                    std::memcpy(&want[o * vs], &v.data[size_t((z * v.dims[1] + y) * v.dims[0] + x) * vs], vs);
                  }
              ASSERT_TRUE(got == want) << "brick " << bx << "," << by << "," << bz << " b=" << b << " g=" << g;
            }
      }
  }
}

TEST_F(Zarr, RangesAreLearntFromDecodedChunks) {
  const auto& c = find("v3_sharded");
  auto src = open_source(spec_of(c), 8ull << 20);
  Vol v = raw_level(c, 0);
  const int b = 16, g = 1;
  // The coarsest level was read for the value range; level 0's chunks are not yet seen.
  EXPECT_FALSE(src->brick_range(0, {1, 1, 1}, b, g).has_value());
  std::vector<uint8_t> buf(size_t((b + 2 * g) * (b + 2 * g) * (b + 2 * g)) * v.vs());
  src->read_brick(0, {1, 1, 1}, b, g, buf.data());
  auto r = src->brick_range(0, {1, 1, 1}, b, g);
  ASSERT_TRUE(r.has_value());
  double lo = 1e30, hi = -1e30;
  for (size_t i = 0; i < buf.size() / v.vs(); ++i) {
    lo = std::min(lo, load_voxel(buf.data(), v.dtype, i));
    hi = std::max(hi, load_voxel(buf.data(), v.dtype, i));
  }
  EXPECT_LE((*r)[0], lo);
  EXPECT_GE((*r)[1], hi);
  // Conservative but not loose: within the min and max of the chunks the brick touches.
  double clo = 1e30, chi = -1e30;
  for (int64_t z = 0; z < 48; ++z)
    for (int64_t y = 0; y < 48; ++y)
      for (int64_t x = 0; x < 48; ++x) {
        clo = std::min(clo, v.at(x, y, z));
        chi = std::max(chi, v.at(x, y, z));
      }
  EXPECT_GE((*r)[0], clo);
  EXPECT_LE((*r)[1], chi);
  // A brick inside missing chunks is the fill value once read.
  const auto& mc = find("v3_sharded_missing");
  auto ms = open_source(spec_of(mc), 8ull << 20);
  ms->read_brick(0, {3, 3, 3}, b, 0, buf.data());
  auto mr = ms->brick_range(0, {3, 3, 3}, b, 0);
  ASSERT_TRUE(mr.has_value());
  EXPECT_EQ((*mr)[0], 0);
  EXPECT_EQ((*mr)[1], 0);
}

TEST_F(Zarr, LearntRangesPersistInTheCacheFolderOnly) {
  const auto& c = find("v3_sharded");
  const std::string spec = spec_of(c);
  TempDir cache;
  ::setenv("GRIDLEAP_RANGE_CACHE", cache.path.c_str(), 1);
  const int b = 16, g = 1;
  std::vector<uint8_t> buf(size_t((b + 2 * g) * (b + 2 * g) * (b + 2 * g)) * 2);
  std::optional<std::array<double, 2>> seen;
  std::string file;
  {
    auto src = open_source(spec, 8ull << 20);
    file = dynamic_cast<ZarrSource&>(*src).range_file();
    src->read_brick(0, {1, 1, 1}, b, g, buf.data());
    seen = src->brick_range(0, {1, 1, 1}, b, g);
    ASSERT_TRUE(seen.has_value());
  }
  EXPECT_EQ(fs::path(file).parent_path(), cache.path);
  EXPECT_TRUE(fs::exists(file));
  {
    auto src = open_source(spec, 8ull << 20);
    EXPECT_EQ(src->brick_range(0, {1, 1, 1}, b, g), seen);  // known before any level-0 read
    EXPECT_FALSE(src->brick_range(0, {3, 3, 4}, b, g).has_value());
  }
  ::unsetenv("GRIDLEAP_RANGE_CACHE");
  // Nothing was written inside the image.
  for (auto& e : fs::recursive_directory_iterator(spec))
    EXPECT_EQ(e.path().string().find("range"), std::string::npos) << e.path();
}

TEST_F(Zarr, LevelsBeyondTheSourcesAreBuiltAsTheModelSays) {
  const auto& c = find("v2_single_big");
  auto src = open_source(spec_of(c), 8ull << 20);
  Vol v = raw_level(c, 0);
  const std::array<double, 3> sp = c["spacing"].get<std::array<double, 3>>();
  auto want = naive_levels(v, sp, kZarrBuiltLevelBrick);
  ASSERT_EQ(src->info().levels.size(), want.size());
  ASSERT_GT(want.size(), 1u);
  for (size_t L = 1; L < want.size(); ++L) {
    EXPECT_EQ(src->info().levels[L].dims, want[L].dims);
    EXPECT_TRUE(whole_level(*src, int(L)) == want[L].data) << "level " << L;
    EXPECT_EQ(level_step(src->info(), int(L)), double(1 << L));
  }
  // Brick ranges of built levels are known without a read.
  EXPECT_TRUE(src->brick_range(1, {0, 0, 0}, 16, 1).has_value());
}

TEST_F(Zarr, OwnPyramidThatHalvesTwoAxes) {
  const auto& c = find("v3_xy_pyramid");
  auto src = open_source(spec_of(c), 8ull << 20);
  const auto& lv = src->info().levels;
  ASSERT_EQ(lv.size(), 3u);
  EXPECT_EQ(lv[1].dims, (Dims3{64, 64, 16}));
  EXPECT_EQ(lv[2].dims, (Dims3{32, 32, 16}));
  // World box 128 x 128 x 128 (z spacing 8): level 0's smallest edge is 1 (in x), level 1's 2
  // (x, y), level 2's 4 (x, y), while z's edge stays 8.
  EXPECT_DOUBLE_EQ(level_step(src->info(), 1), 2);
  EXPECT_DOUBLE_EQ(level_step(src->info(), 2), 4);
  EXPECT_EQ(lv[1].halved, (std::array<bool, 3>{true, true, false}));
}

TEST_F(Zarr, OmeZarrPyImageWithItsOwnPyramid) {
  const auto& c = find("omezarrpy");
  auto src = open_source(spec_of(c), 8ull << 20);
  const auto& info = src->info();
  EXPECT_EQ(info.dims, (Dims3{64, 64, 64}));
  EXPECT_EQ(info.dtype, DType::U16);
  // ome-zarr-py's default scaler halves y and x only: 64^3, 32x32x64, ..., 4x4x64.
  ASSERT_EQ(info.levels.size(), 5u);
  for (size_t L = 1; L < 5; ++L) {
    EXPECT_EQ(info.levels[L].dims, (Dims3{64 >> L, 64 >> L, 64}));
    EXPECT_DOUBLE_EQ(level_step(info, int(L)), 1.0);  // z keeps level 0's edge, still the smallest
    EXPECT_EQ(info.levels[L].halved, (std::array<bool, 3>{true, true, false}));
  }
  // Its levels are its own mean pyramid; level 0 equals the image (checked above), and each
  // level reads whole.
  for (size_t L = 0; L < info.levels.size(); ++L) (void)whole_level(*src, int(L));
}

TEST_F(Zarr, SelectionOutOfRangeIsAUsageError) {
  const auto& c = find("v2_tczyx");
  std::string base = spec_of(c);
  base = base.substr(0, base.find('?'));
  EXPECT_THROW(open_source(base + "?c=3", 1 << 20), UsageError);
  EXPECT_THROW(open_source(base + "?t=2", 1 << 20), UsageError);
  EXPECT_THROW(open_source(base + "?q=1", 1 << 20), UsageError);
  EXPECT_NO_THROW(open_source(base + "?c=2&t=1", 1 << 20));
}

TEST_F(Zarr, BadInputsFailWithOneLineNamingTheProblem) {
  for (auto& bc : m["bad"]) {
    std::string name = bc["name"], spec = spec_of(bc), expect = bc["expect"];
    SCOPED_TRACE(name);
    std::string msg;
    try {
      auto src = open_source(spec, 8ull << 20);
      if (bc.value("on_read", false)) (void)whole_level(*src, 0);
    } catch (const UsageError& e) {
      ADD_FAILURE() << "usage error for bad data: " << e.what();
    } catch (const Error& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find(expect), std::string::npos) << msg;
    EXPECT_NE(msg.find(name), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

}  // namespace
