// Every input format x dtype imported into a store, and every level of the store compared with a
// mean pyramid computed here by a naive loop, per section 2 of the rendering model (means of the
// children that exist; integers floor(mean + 0.5), float32 the mean in float).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/levels.h"
#include "store/brick_source.h"
#include "store/importer.h"
#include "test_formats.h"

using namespace gridleap;
using namespace testfmt;

namespace {

// Level L+1 from level L: each coarse voxel is the mean of its 1 or 2 children per halved axis.
std::vector<double> coarsen(const std::vector<double>& fine, const Dims3& fd, const LevelDesc& next,
                            DType t) {
  const Dims3& cd = next.dims;
  std::vector<double> out(size_t(cd[0] * cd[1] * cd[2]));
  for (int64_t z = 0; z < cd[2]; ++z)
    for (int64_t y = 0; y < cd[1]; ++y)
      for (int64_t x = 0; x < cd[0]; ++x) {
        double sum = 0;
        int count = 0;
        const int64_t f[3] = {next.halved[0] ? 2 : 1, next.halved[1] ? 2 : 1, next.halved[2] ? 2 : 1};
        for (int64_t dz = 0; dz < f[2]; ++dz)
          for (int64_t dy = 0; dy < f[1]; ++dy)
            for (int64_t dx = 0; dx < f[0]; ++dx) {
              int64_t X = x * f[0] + dx, Y = y * f[1] + dy, Z = z * f[2] + dz;
              if (X >= fd[0] || Y >= fd[1] || Z >= fd[2]) continue;
              sum += fine[size_t((Z * fd[1] + Y) * fd[0] + X)];
              ++count;
            }
        double mean = sum / count;
        out[size_t((z * cd[1] + y) * cd[0] + x)] =
            t == DType::F32 ? double(float(mean)) : std::floor(mean + 0.5);
      }
  return out;
}

struct Format {
  const char* name;
  // Writes `v` (spacing 1,1,3) under dir; returns the input path and fills raw options.
  std::function<std::string(const TempDir&, const TestVolume&, RawOptions&)> write;
};

const std::array<double, 3> kSpacing{1, 1, 3};

std::vector<Format> formats() {
  return {
      {"raw",
       [](const TempDir& d, const TestVolume& v, RawOptions& o) {
         std::string p = d / "in.raw";
         write_raw(p, v, true);
         o.dims = v.dims;
         o.dtype = v.dtype;
         o.spacing = kSpacing;
         o.big_endian = true;
         return p;
       }},
      {"nrrd_gzip",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         NrrdOptions n;
         n.gzip = true;
         n.spacing = kSpacing;
         std::string p = d / "in.nrrd";
         write_nrrd(p, v, n);
         return p;
       }},
      {"nhdr_raw",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         NrrdOptions n;
         n.detached = true;
         n.big_endian = true;
         n.spacing = kSpacing;
         std::string p = d / "in.nhdr";
         write_nrrd(p, v, n);
         return p;
       }},
      {"nii",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         NiftiOptions n;
         n.pixdim = {1, 1, 3};
         std::string p = d / "in.nii";
         write_nifti(p, v, n);
         return p;
       }},
      {"nii_gz",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         NiftiOptions n;
         n.pixdim = {1, 1, 3};
         n.gzip = true;
         std::string p = d / "in.nii.gz";
         write_nifti(p, v, n);
         return p;
       }},
      {"tiff",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         std::string p = d / "in.tif";
         TiffWriteOptions t;
         t.description = "ImageJ=1.54f\nimages=11\nspacing=3\n";  // z spacing 3, x/y 1
         t.xres = 1;
         t.yres = 1;
         write_tiff_pages(p, tiff_pages_of(v), t);
         return p;
       }},
      {"tiff_folder",
       [](const TempDir& d, const TestVolume& v, RawOptions&) {
         std::string p = d / "in_slices";
         TiffWriteOptions t;
         t.description = "ImageJ=1.54f\nspacing=3\n";
         t.xres = 1;
         t.yres = 1;
         write_tiff_folder(p, v, 3, "slice_", t);
         return p;
       }},
  };
}

class RoundTrip : public testing::TestWithParam<std::tuple<int, DType>> {};

std::string label(const testing::TestParamInfo<std::tuple<int, DType>>& p) {
  return std::string(formats()[size_t(std::get<0>(p.param))].name) + "_" + dtype_name(std::get<1>(p.param));
}

INSTANTIATE_TEST_SUITE_P(All, RoundTrip,
                         testing::Combine(testing::Range(0, 7),
                                          testing::Values(DType::U8, DType::U16, DType::I16, DType::F32)),
                         label);

TEST_P(RoundTrip, EveryLevelEqualsNaiveMeanPyramid) {
  const Format f = formats()[size_t(std::get<0>(GetParam()))];
  const DType t = std::get<1>(GetParam());
  TempDir dir;
  // Odd and anisotropic: with brick 16 and spacing 1,1,3, x and y halve before z does.
  const Dims3 dims{37, 21, 11};
  auto v = make_volume(dims, t, 61, /*exact_means=*/true);
  RawOptions raw;
  std::string input = f.write(dir, v, raw);
  ImportOptions io;
  io.brick = 16;
  io.ghost = 1;
  io.threads = 2;
  io.progress = false;
  std::string store = dir / "out.store";
  import_volume(input, raw, io, store);

  auto src = open_source(store, 64ull << 20);
  const SourceInfo& info = src->info();
  ASSERT_EQ(info.dims, dims);
  ASSERT_EQ(info.dtype, t);
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(info.spacing[a], kSpacing[a]) << "axis " << a;
  const auto want_levels = compute_levels(dims, kSpacing, 16);
  ASSERT_GE(want_levels.size(), 3u);
  ASSERT_EQ(info.levels.size(), want_levels.size());

  std::vector<double> level(v.voxels());
  double lo = INFINITY, hi = -INFINITY;
  for (size_t i = 0; i < v.voxels(); ++i) {
    level[i] = load_voxel(v.bytes.data(), t, i);
    lo = std::min(lo, level[i]);
    hi = std::max(hi, level[i]);
  }
  EXPECT_DOUBLE_EQ(info.value_range[0], lo);
  EXPECT_DOUBLE_EQ(info.value_range[1], hi);
  Dims3 ld = dims;
  for (size_t L = 0; L < want_levels.size(); ++L) {
    if (L > 0) {
      level = coarsen(level, ld, want_levels[L], t);
      ld = want_levels[L].dims;
    }
    ASSERT_EQ(info.levels[L].dims, ld) << "level " << L;
    std::vector<unsigned char> got(size_t(ld[0] * ld[1] * ld[2]) * dtype_size(t));
    src->read_box(int(L), {0, 0, 0}, ld, got.data());
    size_t bad = 0;
    for (size_t i = 0; i < level.size(); ++i)
      if (load_voxel(got.data(), t, i) != level[i] && bad++ < 5)
        ADD_FAILURE() << f.name << " level " << L << " voxel " << i << ": got "
                      << load_voxel(got.data(), t, i) << ", want " << level[i];
    EXPECT_EQ(bad, 0u) << "level " << L;
  }
}

}  // namespace
