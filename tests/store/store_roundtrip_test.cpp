#include "store/importer.h"
#include "store/store.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

struct Case {
  DType dtype;
  Dims3 dims;
  std::array<double, 3> spacing;
  int64_t brick, ghost;
  const char* codec;
};

void check_roundtrip(const Case& c, unsigned seed) {
  TempDir dir;
  Vol v = random_volume(c.dtype, c.dims, seed);
  MemReader reader(v, c.spacing);
  ImportOptions o;
  o.brick = c.brick;
  o.ghost = c.ghost;
  o.compression = c.codec;
  o.threads = 2;
  o.progress = false;
  std::string path = dir.file("vol.glstore");
  ImportResult r = import_volume(reader, o, path);
  EXPECT_EQ(r.input_bytes, v.data.size());
  EXPECT_EQ(r.output_bytes, std::filesystem::file_size(path));

  auto src = open_source(path, 64 << 20);
  const SourceInfo& info = src->info();
  EXPECT_EQ(info.id, "vol");
  EXPECT_EQ(info.dims, c.dims);
  EXPECT_EQ(info.dtype, c.dtype);
  EXPECT_EQ(info.spacing, c.spacing);
  EXPECT_EQ(info.disk_brick, c.brick);
  EXPECT_EQ(info.ghost, c.ghost);
  EXPECT_EQ(info.compression, c.codec);
  EXPECT_EQ(info.metadata.value("source", ""), "test");
  double lo = 1e300, hi = -1e300;
  for (size_t i = 0; i < v.count(); ++i) {
    lo = std::min(lo, load_voxel(v.data.data(), v.dtype, i));
    hi = std::max(hi, load_voxel(v.data.data(), v.dtype, i));
  }
  EXPECT_EQ(info.value_range[0], lo);
  EXPECT_EQ(info.value_range[1], hi);

  auto expect = naive_levels(v, c.spacing, c.brick);
  ASSERT_EQ(info.levels.size(), expect.size());
  for (size_t L = 0; L < expect.size(); ++L) {
    ASSERT_EQ(info.levels[L].dims, expect[L].dims) << "level " << L;
    std::vector<uint8_t> got(expect[L].data.size());
    src->read_box(int(L), {0, 0, 0}, expect[L].dims, got.data());
    ASSERT_EQ(got, expect[L].data) << dtype_name(c.dtype) << " level " << L;
  }
  // A box that straddles disk bricks.
  const Dims3& d = expect[0].dims;
  if (d[0] < 3 || d[1] < 4 || d[2] < 5) return;
  Dims3 blo{d[0] / 3, d[1] / 4, d[2] / 5}, bhi{d[0] - 1, d[1] * 3 / 4 + 1, d[2]};
  std::vector<uint8_t> got(size_t((bhi[0] - blo[0]) * (bhi[1] - blo[1]) * (bhi[2] - blo[2])) * v.vs());
  src->read_box(0, blo, bhi, got.data());
  size_t o2 = 0;
  for (int64_t z = blo[2]; z < bhi[2]; ++z)
    for (int64_t y = blo[1]; y < bhi[1]; ++y)
      for (int64_t x = blo[0]; x < bhi[0]; ++x, ++o2)
        ASSERT_EQ(load_voxel(got.data(), v.dtype, o2), v.at(x, y, z));
}

}  // namespace

TEST(StoreRoundTrip, EveryDtypeOddShapeEveryLevel) {
  unsigned seed = 1;
  for (DType t : {DType::U8, DType::U16, DType::I16, DType::F32}) {
    SCOPED_TRACE(dtype_name(t));
    check_roundtrip({t, {37, 23, 45}, {1, 1, 1}, 16, 1, "lz4"}, seed++);
  }
}

TEST(StoreRoundTrip, AnisotropicSpacingAndShape) {
  unsigned seed = 10;
  for (DType t : {DType::U8, DType::U16, DType::I16, DType::F32}) {
    SCOPED_TRACE(dtype_name(t));
    check_roundtrip({t, {70, 33, 9}, {0.5, 0.5, 2.0}, 16, 2, "zstd"}, seed++);
  }
}

TEST(StoreRoundTrip, CompressionNoneAndNoGhostsAndFlatVolume) {
  check_roundtrip({DType::I16, {51, 17, 34}, {1, 2, 1}, 16, 0, "none"}, 20);
  check_roundtrip({DType::F32, {40, 3, 1}, {1, 1, 1}, 16, 1, "lz4"}, 21);
  check_roundtrip({DType::U16, {1, 1, 1}, {1, 1, 1}, 16, 1, "lz4"}, 22);
}

TEST(StoreRoundTrip, LargerBricks) {
  check_roundtrip({DType::U8, {131, 65, 70}, {1, 1, 1}, 64, 1, "lz4"}, 30);
}

TEST(StoreRoundTrip, IndexRangesCoverStoredVoxels) {
  TempDir dir;
  Vol v = random_volume(DType::I16, {40, 35, 20}, 5);
  MemReader reader(v);
  ImportOptions o;
  o.brick = 16;
  o.progress = false;
  import_volume(reader, o, dir.file("r.glstore"));
  Store s(dir.file("r.glstore"));
  for (size_t i = 0; i < s.entries().size(); ++i) {
    auto& e = s.entries()[i];
    auto raw = s.read_brick(i);
    double lo = 1e300, hi = -1e300;
    for (size_t k = 0; k < raw.size() / 2; ++k) {
      lo = std::min(lo, load_voxel(raw.data(), DType::I16, k));
      hi = std::max(hi, load_voxel(raw.data(), DType::I16, k));
    }
    EXPECT_EQ(e.vmin, lo);
    EXPECT_EQ(e.vmax, hi);
  }
}
