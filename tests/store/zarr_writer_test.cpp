// OME-Zarr export: every level of a store written as Zarr v2, v3 and v3 sharded, read back by
// zarr-python (tests/store/zarr_dump.py) and by gridleap's reader, equals the store's levels;
// a failed export leaves nothing behind.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "store/importer.h"
#include "store/store.h"
#include "store/zarr_source.h"
#include "store/zarr_writer.h"
#include "store_test_util.h"
#include "zarr_test_util.h"

namespace fs = std::filesystem;
using namespace gltest;

namespace {

std::vector<uint8_t> level_of(BrickSource& s, int L) {
  const Dims3& n = s.info().levels[L].dims;
  std::vector<uint8_t> out(size_t(n[0] * n[1] * n[2]) * dtype_size(s.info().dtype));
  s.read_box(L, {0, 0, 0}, n, out.data());
  return out;
}

std::vector<uint8_t> slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

TEST(ZarrWriter, ExportsReadBackByZarrPythonAndGridleapEqualTheStore) {
  if (!fs::exists(test_python())) GTEST_SKIP() << test_python() << " missing: run deploy/install-python.sh";
  TempDir dir;
  struct Export {
    std::string store, out;
    int version;
  };
  std::vector<Export> exports;
  for (DType t : {DType::U16, DType::F32}) {
    Vol v = random_volume(t, {37, 50, 29}, 5);
    MemReader reader(v, {1.0, 0.5, 2.0});
    ImportOptions o;
    o.brick = 16;
    o.progress = false;
    std::string store = dir.file(std::string("s_") + dtype_name(t) + ".glstore");
    import_volume(reader, o, store);
    StoreSource src(store, 16ull << 20);
    ASSERT_GE(src.info().levels.size(), 3u);
    struct Variant {
      int version;
      int64_t chunk, shard;
      std::string codec;
    };
    for (const Variant& var : {Variant{2, 16, 0, "blosc"}, Variant{2, 8, 0, "zstd"}, Variant{3, 16, 0, "zstd"},
                               Variant{3, 8, 16, "blosc"}, Variant{3, 8, 32, "none"}}) {
      ZarrWriteOptions w{var.version, var.chunk, var.shard, var.codec};
      std::string out = dir.file(std::string(dtype_name(t)) + "_v" + std::to_string(var.version) + "_" +
                                 std::to_string(var.chunk) + "_" + std::to_string(var.shard) + var.codec + ".ome.zarr");
      auto r = write_ome_zarr(src, out, w);
      EXPECT_GT(r.chunks, 0u);
      exports.push_back({store, out, var.version});
    }
  }
  // One zarr-python run reads them all.
  std::string cmd = test_python() + " " + GRIDLEAP_SOURCE_DIR + "/tests/store/zarr_dump.py";
  for (size_t i = 0; i < exports.size(); ++i) cmd += (i == 0 || i == 3 ? " +" : " ") + exports[i].out;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  for (auto& e : exports) {
    SCOPED_TRACE(e.out);
    StoreSource src(e.store, 16ull << 20);
    auto meta = nlohmann::json::parse(slurp(e.out + ".json"));
    EXPECT_EQ(meta["zarr_format"], e.version);
    EXPECT_EQ(meta["ome_zarr_py_agrees"], true);
    ZarrSource back(e.out, 16ull << 20);
    ASSERT_EQ(back.info().levels.size(), src.info().levels.size());
    EXPECT_EQ(back.info().spacing, src.info().spacing);
    EXPECT_EQ(back.info().value_range, src.info().value_range);
    for (size_t L = 0; L < src.info().levels.size(); ++L) {
      auto want = level_of(src, int(L));
      EXPECT_TRUE(slurp(e.out + ".dump.L" + std::to_string(L) + ".raw") == want) << "zarr-python, level " << L;
      EXPECT_TRUE(level_of(back, int(L)) == want) << "gridleap, level " << L;
      EXPECT_EQ(back.info().levels[L].dims, src.info().levels[L].dims);
    }
  }
}

TEST(ZarrWriter, RefusesBadOptionsAndExistingOutputsWritingNothing) {
  TempDir dir;
  auto src = open_source("procedural:marschner-lobb?size=20", 1 << 20);
  std::string out = dir.file("o.ome.zarr");
  EXPECT_THROW(write_ome_zarr(*src, out, {2, 16, 32, "blosc"}), UsageError);
  EXPECT_THROW(write_ome_zarr(*src, out, {3, 16, 24, "blosc"}), UsageError);
  EXPECT_THROW(write_ome_zarr(*src, out, {4, 16, 0, "blosc"}), UsageError);
  EXPECT_THROW(write_ome_zarr(*src, out, {3, 16, 0, "lzma"}), UsageError);
  EXPECT_TRUE(fs::is_empty(dir.path));
  write_ome_zarr(*src, out, {3, 16, 0, "blosc"});
  EXPECT_THROW(write_ome_zarr(*src, out, {3, 16, 0, "blosc"}), UsageError);
  // A write failure (the parent is a file) leaves no partial folder.
  std::ofstream(dir.file("f")) << "x";
  EXPECT_THROW(write_ome_zarr(*src, dir.file("f") + "/o.ome.zarr", {3, 16, 0, "blosc"}), Error);
  for (auto& e : fs::directory_iterator(dir.path)) EXPECT_EQ(e.path().string().find(".partial"), std::string::npos);
}

}  // namespace
