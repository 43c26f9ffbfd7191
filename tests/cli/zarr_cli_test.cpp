// `gridleap export` to OME-Zarr and back, end to end: every level of an import of the export
// equals the original store's (through `gridleap extract`), `info` describes the image, and a
// converged reference render of the store and of its exports (v2, v3, v3 sharded) are the same
// PNG byte for byte. Bad options and an existing output fail without writing anything.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_test_util.h"

namespace fs = std::filesystem;

namespace {

using gltest::Result;
using gltest::run;
using gltest::slurp;

class ZarrCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("gridleap_zarr_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    // uint16, odd sizes and anisotropic spacing, so levels halve unevenly.
    const int nx = 70, ny = 64, nz = 45;
    std::vector<uint16_t> v(size_t(nx) * ny * nz);
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x) {
          double r = std::hypot(x - 35.0, y - 30.0, 2.0 * (z - 22.0));
          v[size_t((z * ny + y) * nx + x)] = uint16_t(r < 28 ? 4000 + 900 * std::sin(x * 0.3) * std::cos(y * 0.2) + 30 * z : 0);
        }
    std::ofstream(dir / "v.raw", std::ios::binary).write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * 2));
    store = (dir / "v.glstore").string();
    Result r = run("import " + (dir / "v.raw").string() + " --dims 70,64,45 --dtype uint16 --spacing 1,1,2 -q -o " + store);
    ASSERT_EQ(r.rc, 0) << r.out;
  }
  void TearDown() override { fs::remove_all(dir); }
  nlohmann::json info(const std::string& src) {
    Result r = run("info '" + src + "'");
    EXPECT_EQ(r.rc, 0) << r.out;
    return nlohmann::json::parse(r.out);
  }
  std::vector<uint8_t> extract(const std::string& src, int level) {
    fs::path out = dir / ("x" + std::to_string(level) + ".raw");
    Result r = run("extract '" + src + "' --level " + std::to_string(level) + " -o " + out.string());
    EXPECT_EQ(r.rc, 0) << r.out;
    auto b = slurp(out);
    fs::remove(out);
    return b;
  }
  std::vector<uint8_t> render(const std::string& src, const std::string& name) {
    fs::path out = dir / (name + ".png");
    Result r = run("render '" + src + "' --engine reference --size 48x40 -o " + out.string());
    EXPECT_EQ(r.rc, 0) << r.out;
    return slurp(out);
  }
  fs::path dir;
  std::string store;
};

TEST_F(ZarrCli, ExportImportRoundTripAndIdenticalRenders) {
  nlohmann::json orig = info(store);
  const size_t levels = orig["levels"].size();
  ASSERT_GE(levels, 2u);
  const std::vector<uint8_t> png = render(store, "store");
  ASSERT_GT(png.size(), 100u);
  struct Variant {
    std::string name, args;
  };
  for (const Variant& v : {Variant{"v2", "--zarr-version 2 --chunk 32"}, Variant{"v3", "--zarr-version 3 --chunk 32 --codec zstd"},
                           Variant{"v3s", "--zarr-version 3 --chunk 16 --shard 32"}}) {
    SCOPED_TRACE(v.name);
    std::string z = (dir / (v.name + ".ome.zarr")).string();
    Result r = run("export " + store + " -o " + z + " " + v.args);
    ASSERT_EQ(r.rc, 0) << r.out;
    nlohmann::json zi = info(z);
    EXPECT_EQ(zi["format"], "ome-zarr");
    EXPECT_EQ(zi["dims"], orig["dims"]);
    EXPECT_EQ(zi["spacing"], orig["spacing"]);
    EXPECT_EQ(zi["dtype"], "uint16");
    EXPECT_EQ(zi["channels"], 1);
    EXPECT_EQ(zi["value_range"], orig["value_range"]);
    ASSERT_EQ(zi["levels"].size(), levels);
    EXPECT_EQ(zi["levels"][0]["chunks"][0], v.name == "v3s" ? 16 : 32);
    EXPECT_EQ(zi["metadata"]["ome_zarr"]["zarr_format"], v.name == "v2" ? 2 : 3);
    // Every level of the export, and of an import of it, equals the store's.
    std::string back = (dir / (v.name + ".glstore")).string();
    r = run("import " + z + " -q -o " + back);
    ASSERT_EQ(r.rc, 0) << r.out;
    for (size_t L = 0; L < levels; ++L) {
      EXPECT_EQ(zi["levels"][L]["dims"], orig["levels"][L]["dims"]);
      auto want = extract(store, int(L));
      ASSERT_FALSE(want.empty());
      EXPECT_TRUE(extract(z, int(L)) == want) << "export level " << L;
      EXPECT_TRUE(extract(back, int(L)) == want) << "import level " << L;
    }
    EXPECT_TRUE(render(z, v.name) == png) << "render of the " << v.name << " export differs";
  }
}

TEST_F(ZarrCli, BadOptionsAndAnExistingOutputWriteNothing) {
  std::string z = (dir / "o.ome.zarr").string();
  Result r = run("export " + store + " -o " + z + " --zarr-version 2 --shard 64");
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--shard"), std::string::npos) << r.out;
  r = run("export " + store + " -o " + z + " --chunk 32 --shard 48");
  EXPECT_EQ(r.rc, 2) << r.out;
  r = run("export " + store + " -o " + z + " --codec lzma");
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_FALSE(fs::exists(z));
  for (auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().string().find(".partial"), std::string::npos) << e.path();
  r = run("export " + store + " -o " + z);
  ASSERT_EQ(r.rc, 0) << r.out;
  r = run("export " + store + " -o " + z);
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("already exists"), std::string::npos) << r.out;
  // Bad metadata through the CLI: one line naming the file and field, exit 1.
  std::ofstream(fs::path(z) / "0" / "zarr.json") << "{\"zarr_format\": 3, \"node_type\": \"array\"}";
  r = run("info " + z);
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("0/zarr.json: field 'shape': missing"), std::string::npos) << r.out;
}

}  // namespace
