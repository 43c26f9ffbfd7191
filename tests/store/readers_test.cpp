// Every input format and dtype read back through open_volume and compared byte for byte with
// the array the test wrote (writers in test_formats.h, independent of the readers).
#include <gtest/gtest.h>

#include <sys/resource.h>

#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "store/volume_reader.h"
#include "test_formats.h"

using namespace gridleap;
using namespace testfmt;

namespace {

const DType kAllTypes[] = {DType::U8, DType::U16, DType::I16, DType::F32};
const Dims3 kOdd{13, 7, 5};

std::string type_label(const testing::TestParamInfo<DType>& p) { return dtype_name(p.param); }

// Reads the whole volume in slabs of `slab` slices, as the importer does.
std::vector<unsigned char> read_all(VolumeReader& r, int64_t slab = 2) {
  const auto& d = r.info().dims;
  size_t slice = size_t(d[0] * d[1]) * dtype_size(r.info().dtype);
  std::vector<unsigned char> out(slice * size_t(d[2]));
  for (int64_t z = 0; z < d[2]; z += slab) {
    int64_t n = std::min(slab, d[2] - z);
    r.read_slices(z, n, out.data() + size_t(z) * slice);
  }
  return out;
}

// First differing voxel, for a readable failure.
::testing::AssertionResult same_voxels(const TestVolume& want, const std::vector<unsigned char>& got) {
  if (got.size() != want.bytes.size())
    return ::testing::AssertionFailure() << "size " << got.size() << " != " << want.bytes.size();
  size_t es = want.esize();
  for (size_t i = 0; i < want.voxels(); ++i)
    if (std::memcmp(got.data() + i * es, want.bytes.data() + i * es, es) != 0)
      return ::testing::AssertionFailure()
             << "voxel " << i << ": got " << load_voxel(got.data(), want.dtype, i) << ", want "
             << load_voxel(want.bytes.data(), want.dtype, i);
  return ::testing::AssertionSuccess();
}

void expect_volume(VolumeReader& r, const TestVolume& v, std::array<double, 3> spacing) {
  EXPECT_EQ(r.info().dims, v.dims);
  EXPECT_EQ(r.info().dtype, v.dtype);
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(r.info().spacing[a], spacing[a]) << "axis " << a;
  EXPECT_TRUE(same_voxels(v, read_all(r, 2)));
}

// The error's message: one line naming `name`, and each of `parts`.
void expect_error(const std::function<void()>& f, const std::string& name,
                  std::vector<std::string> parts = {}, int exit_code = 1) {
  try {
    f();
    ADD_FAILURE() << "no error for " << name;
  } catch (const Error& e) {
    std::string m = e.what();
    // SHOW_ERRORS=1 prints every message, to review their wording.
    if (std::getenv("SHOW_ERRORS")) std::fprintf(stderr, "ERR: %s\n", m.c_str());
    EXPECT_NE(m.find(name), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_EQ(e.exit_code(), exit_code) << m;
    for (auto& p : parts) EXPECT_NE(m.find(p), std::string::npos) << "'" << p << "' not in: " << m;
  }
}

void open_and_read(const std::string& path, const RawOptions& raw = {}) {
  auto r = open_volume(path, raw);
  read_all(*r, 3);
}

void truncate_file(const std::string& path, uint64_t size) { std::filesystem::resize_file(path, size); }

}  // namespace

TEST(Readers, HostIsLittleEndian) { ASSERT_TRUE(little_endian_host()); }

// ---------------------------------------------------------------- raw

class RawTypes : public testing::TestWithParam<DType> {};
INSTANTIATE_TEST_SUITE_P(All, RawTypes, testing::ValuesIn(kAllTypes), type_label);

TEST_P(RawTypes, LittleAndBigEndianRoundTrip) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 11);
  for (bool big : {false, true}) {
    std::string p = dir / (big ? "v_be.raw" : "v_le.raw");
    write_raw(p, v, big);
    RawOptions o;
    o.dims = v.dims;
    o.dtype = v.dtype;
    o.spacing = {1, 1, 3};
    o.big_endian = big;
    auto r = open_volume(p, o);
    expect_volume(*r, v, {1, 1, 3});
  }
}

TEST(Raw, ReadsOutOfOrderAndInOneGo) {
  TempDir dir;
  auto v = make_volume({9, 4, 6}, DType::U16, 3);
  std::string p = dir / "v.bin";
  write_raw(p, v);
  RawOptions o;
  o.dims = v.dims;
  o.dtype = v.dtype;
  auto r = open_volume(p, o);
  EXPECT_TRUE(same_voxels(v, read_all(*r, 6)));
  // A backward jump reopens, a forward one skips.
  std::vector<unsigned char> s(9 * 4 * 2);
  r->read_slices(1, 1, s.data());
  EXPECT_EQ(0, std::memcmp(s.data(), v.slice(1), s.size()));
  r->read_slices(4, 1, s.data());
  EXPECT_EQ(0, std::memcmp(s.data(), v.slice(4), s.size()));
}

TEST(Raw, WrongSizeNamesFileAndBothSizes) {
  TempDir dir;
  auto v = make_volume({10, 10, 10}, DType::U16);
  std::string p = dir / "wrong.raw";
  write_raw(p, v);  // 2000 bytes
  RawOptions o;
  o.dims = Dims3{10, 10, 11};
  o.dtype = DType::U16;
  expect_error([&] { open_volume(p, o); }, p, {"2000", "2200"});
}

TEST(Raw, MissingDimsOrDtypeIsUsageError) {
  TempDir dir;
  std::string p = dir / "v.dat";
  write_file(p, std::string(8, 'x'));
  RawOptions o;
  expect_error([&] { open_volume(p, o); }, p, {"--dims"}, 2);
  o.dims = Dims3{2, 2, 2};
  expect_error([&] { open_volume(p, o); }, p, {"--dtype"}, 2);
}

TEST(Raw, UnknownDtypeIsUsageError) {
  try {
    parse_dtype("int32", "--dtype");
    ADD_FAILURE();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("int32"), std::string::npos);
    EXPECT_EQ(e.exit_code(), 2);
  }
}

TEST(Readers, MissingFileNamesIt) {
  TempDir dir;
  for (std::string name : {"nope.raw", "nope.nrrd", "nope.nhdr", "nope.nii", "nope.nii.gz", "nope.tif"}) {
    std::string p = dir / name;
    RawOptions o;
    o.dims = Dims3{1, 1, 1};
    o.dtype = DType::U8;
    expect_error([&] { open_volume(p, o); }, p, {"no such file"});
  }
}

// ---------------------------------------------------------------- NRRD

struct NrrdCase {
  bool gzip, detached, big;
};

class NrrdTypes : public testing::TestWithParam<DType> {};
INSTANTIATE_TEST_SUITE_P(All, NrrdTypes, testing::ValuesIn(kAllTypes), type_label);

TEST_P(NrrdTypes, AllEncodingsLayoutsAndEndians) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 21);
  int k = 0;
  for (bool gzip : {false, true})
    for (bool detached : {false, true})
      for (bool big : {false, true}) {
        NrrdOptions o;
        o.gzip = gzip;
        o.detached = detached;
        o.big_endian = big;
        o.spacing = {1, 1, 3};
        std::string p = dir / ("v" + std::to_string(k++) + (detached ? ".nhdr" : ".nrrd"));
        write_nrrd(p, v, o);
        SCOPED_TRACE(p + (gzip ? " gzip" : " raw") + (big ? " big" : " little"));
        auto r = open_volume(p, {});
        expect_volume(*r, v, {1, 1, 3});
      }
}

TEST(Nrrd, SpaceDirectionLengthsAreTheSpacing) {
  TempDir dir;
  auto v = make_volume({6, 5, 4}, DType::I16, 5);
  NrrdOptions o;
  o.space_directions = true;
  o.spacing = {0.5, 0.75, 2.5};
  std::string p = dir / "dirs.nrrd";
  write_nrrd(p, v, o);
  auto r = open_volume(p, {});
  expect_volume(*r, v, {0.5, 0.75, 2.5});
}

TEST(Nrrd, ByteSkipAndLineSkip) {
  TempDir dir;
  auto v = make_volume({5, 3, 4}, DType::U16, 8);
  // Detached data with a 2-line text preamble and 7 junk bytes before the voxels.
  std::string h = "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 5 3 4\nendian: little\n"
                  "encoding: raw\nline skip: 2\nbyte skip: 7\ndata file: d.raw\n";
  write_file(dir / "skip.nhdr", h);
  std::string data = "line one\nline two\n1234567";
  data.append(reinterpret_cast<const char*>(v.bytes.data()), v.bytes.size());
  write_file(dir / "d.raw", data);
  auto r = open_volume(dir / "skip.nhdr", {});
  expect_volume(*r, v, {1, 1, 1});
}

TEST(Nrrd, GzipByteSkipCountsDecompressedBytes) {
  TempDir dir;
  auto v = make_volume({4, 4, 3}, DType::F32, 9);
  std::string h = "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 3\nendian: little\n"
                  "encoding: gzip\nbyte skip: 10\ndata file: d.raw.gz\n";
  write_file(dir / "skip.nhdr", h);
  std::vector<unsigned char> raw(10, 0xAB);
  raw.insert(raw.end(), v.bytes.begin(), v.bytes.end());
  auto gz = gzip_bytes(raw.data(), raw.size());
  write_file(dir / "d.raw.gz", gz.data(), gz.size());
  auto r = open_volume(dir / "skip.nhdr", {});
  expect_volume(*r, v, {1, 1, 1});
}

TEST(Nrrd, BadInputs) {
  TempDir dir;
  auto v = make_volume({6, 5, 4}, DType::U16, 2);
  {  // malformed header
    std::string p = dir / "garbage.nrrd";
    write_file(p, "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 6 5\nencoding: raw\n\nxxxx");
    expect_error([&] { open_volume(p, {}); }, p);
    std::string t = dir / "cuthead.nrrd";  // ends inside the header
    write_file(t, "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 6 5 4\nendi");
    expect_error([&] { open_volume(t, {}); }, t, {"header"});
    std::string q = dir / "notnrrd.nrrd";
    write_file(q, "hello world\n");
    expect_error([&] { open_volume(q, {}); }, q);
  }
  {  // truncated attached raw data
    std::string p = dir / "short.nrrd";
    write_nrrd(p, v, {});
    truncate_file(p, std::filesystem::file_size(p) - 5);
    expect_error([&] { open_and_read(p); }, p, {"truncated"});
  }
  {  // truncated gzip data: found while streaming
    NrrdOptions o;
    o.gzip = true;
    o.detached = true;
    std::string p = dir / "shortgz.nhdr";
    std::string dp = write_nrrd(p, v, o);
    truncate_file(dp, std::filesystem::file_size(dp) / 2);
    expect_error([&] { open_and_read(p); }, dp);
  }
  {  // missing detached data file
    NrrdOptions o;
    o.detached = true;
    o.data_name = "gone.raw";
    std::string p = dir / "nodata.nhdr";
    std::string dp = write_nrrd(p, v, o);
    std::filesystem::remove(dp);
    expect_error([&] { open_volume(p, {}); }, p, {"gone.raw"});
  }
  {  // 4D
    std::string p = dir / "four.nrrd";
    write_file(p, "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\n\n" + std::string(16, 'a'));
    expect_error([&] { open_volume(p, {}); }, p, {"dimension 4"});
  }
  {  // unsupported type
    std::string p = dir / "double.nrrd";
    write_file(p, "NRRD0004\ntype: double\ndimension: 3\nsizes: 1 1 2\nendian: little\nencoding: raw\n\n" +
                      std::string(16, 'a'));
    expect_error([&] { open_volume(p, {}); }, p, {"double"});
  }
  {  // unsupported encoding
    std::string p = dir / "ascii.nrrd";
    write_file(p, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 2\nencoding: ascii\n\n1 2\n");
    expect_error([&] { open_volume(p, {}); }, p, {"ascii"});
  }
}

// ---------------------------------------------------------------- NIfTI-1

class NiftiTypes : public testing::TestWithParam<DType> {};
INSTANTIATE_TEST_SUITE_P(All, NiftiTypes, testing::ValuesIn(kAllTypes), type_label);

TEST_P(NiftiTypes, PlainAndGzipRoundTripWithoutScaling) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 31);
  for (bool gz : {false, true}) {
    NiftiOptions o;
    o.gzip = gz;
    o.pixdim = {1, 1, 3};
    o.scl_slope = 2.5f;
    o.scl_inter = -7;
    std::string p = dir / (gz ? "v.nii.gz" : "v.nii");
    write_nifti(p, v, o);
    SCOPED_TRACE(p);
    auto r = open_volume(p, {});
    expect_volume(*r, v, {1, 1, 3});
    const auto& m = r->info().metadata.at("nifti");
    EXPECT_DOUBLE_EQ(m.at("scl_slope").get<double>(), 2.5);
    EXPECT_DOUBLE_EQ(m.at("scl_inter").get<double>(), -7.0);
  }
}

TEST_P(NiftiTypes, BigEndianFile) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 33);
  NiftiOptions o;
  o.pixdim = {2, 1, 3};
  o.scl_slope = 0.5f;
  o.sform_code = 1;
  const float s[3][4] = {{2, 0, 0, -5}, {0, 1, 0, 6}, {0, 0, 3, 7}};
  std::memcpy(o.srow, s, sizeof s);
  auto h = nifti_header_big_endian(nifti_header(v.dims, nifti_datatype(v.dtype), short(8 * v.esize()), o));
  auto data = swapped(v.bytes, v.esize());
  std::string p = dir / "be.nii";
  write_nifti_bytes(p, h, data.data(), data.size(), false);
  auto r = open_volume(p, {});
  expect_volume(*r, v, {2, 1, 3});
  const auto& m = r->info().metadata.at("nifti");
  EXPECT_DOUBLE_EQ(m.at("scl_slope").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(m.at("affine").at(2).at(3).get<double>(), 7.0);
  EXPECT_DOUBLE_EQ(m.at("affine").at(0).at(0).get<double>(), 2.0);
}

TEST(Nifti, QformAffineIsRecorded) {
  TempDir dir;
  auto v = make_volume({5, 4, 3}, DType::I16, 4);
  NiftiOptions o;
  o.pixdim = {0.5f, 2.0f, 4.0f};
  o.qform_code = 1;
  // 90 degrees about z: a = d = sqrt(1/2).
  o.quatern[2] = float(std::sqrt(0.5));
  o.qoffset[0] = 10;
  o.qoffset[1] = -20;
  o.qoffset[2] = 30;
  o.qfac = -1;
  std::string p = dir / "q.nii";
  write_nifti(p, v, o);
  auto r = open_volume(p, {});
  expect_volume(*r, v, {0.5, 2.0, 4.0});
  const auto& m = r->info().metadata.at("nifti");
  EXPECT_EQ(m.at("qform_code").get<int>(), 1);
  EXPECT_EQ(m.at("sform_code").get<int>(), 0);
  EXPECT_EQ(m.at("datatype").get<std::string>(), "INT16");
  // R = [[0,-1,0],[1,0,0],[0,0,1]], columns scaled by dx, dy, qfac*dz; then the offsets.
  const double want[4][4] = {{0, -2, 0, 10}, {0.5, 0, 0, -20}, {0, 0, -4, 30}, {0, 0, 0, 1}};
  const auto& a = m.at("affine");
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(a.at(i).at(j).get<double>(), want[i][j], 1e-6) << i << "," << j;
}

TEST(Nifti, SformWinsOverQform) {
  TempDir dir;
  auto v = make_volume({3, 3, 2}, DType::F32, 6);
  NiftiOptions o;
  o.pixdim = {1.5f, 1.5f, 1.5f};
  o.qform_code = 1;
  o.sform_code = 2;
  const float s[3][4] = {{-1.5f, 0, 0, 90}, {0, 1.5f, 0.25f, -126}, {0, 0, 1.5f, -72}};
  std::memcpy(o.srow, s, sizeof s);
  std::string p = dir / "s.nii.gz";
  o.gzip = true;
  write_nifti(p, v, o);
  auto r = open_volume(p, {});
  expect_volume(*r, v, {1.5, 1.5, 1.5});
  const auto& m = r->info().metadata.at("nifti");
  EXPECT_EQ(m.at("sform_code").get<int>(), 2);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_DOUBLE_EQ(m.at("affine").at(i).at(j).get<double>(), s[i][j]);
  EXPECT_DOUBLE_EQ(m.at("affine").at(3).at(3).get<double>(), 1.0);
}

TEST(Nifti, Int32AndFloat64AreReadAsFloat32) {
  TempDir dir;
  Dims3 d{7, 3, 2};
  const size_t n = 7 * 3 * 2;
  std::vector<int32_t> iv(n);
  std::vector<double> dv(n);
  TestVolume want;
  want.dims = d;
  want.dtype = DType::F32;
  want.bytes.resize(n * 4);
  for (size_t i = 0; i < n; ++i) {
    iv[i] = int32_t(i * 1000) - 20000;
    float f = float(iv[i]);
    std::memcpy(want.bytes.data() + i * 4, &f, 4);
  }
  NiftiOptions o;
  auto h = nifti_header(d, DT_INT32, 32, o);
  write_nifti_bytes(dir / "i.nii", h, iv.data(), n * 4, false);
  auto r = open_volume(dir / "i.nii", {});
  expect_volume(*r, want, {1, 1, 1});
  EXPECT_EQ(r->info().metadata.at("nifti").at("datatype").get<std::string>(), "INT32");
  for (size_t i = 0; i < n; ++i) {
    dv[i] = double(i) * 0.25 - 3;
    float f = float(dv[i]);
    std::memcpy(want.bytes.data() + i * 4, &f, 4);
  }
  h = nifti_header(d, DT_FLOAT64, 64, o);
  write_nifti_bytes(dir / "d.nii.gz", h, dv.data(), n * 8, true);
  r = open_volume(dir / "d.nii.gz", {});
  expect_volume(*r, want, {1, 1, 1});
}

TEST(Nifti, BadInputs) {
  TempDir dir;
  auto v = make_volume({6, 5, 4}, DType::U16, 2);
  {  // truncated header, plain and gzip
    std::string p = dir / "short.nii";
    write_nifti(p, v, {});
    truncate_file(p, 100);
    expect_error([&] { open_volume(p, {}); }, p, {"header"});
    std::string q = dir / "short.nii.gz";
    auto bytes = read_file(p);
    auto gz = gzip_bytes(bytes.data(), bytes.size());
    write_file(q, gz.data(), gz.size());
    expect_error([&] { open_volume(q, {}); }, q, {"header"});
  }
  {  // malformed: not a NIfTI file at all, bad magic, bad dim[0]
    std::string p = dir / "junk.nii";
    write_file(p, std::string(400, 'j'));
    expect_error([&] { open_volume(p, {}); }, p);
    NiftiOptions o;
    auto h = nifti_header(v.dims, DT_UINT16, 16, o);
    std::memcpy(h.magic, "xyz", 4);
    write_nifti_bytes(p, h, v.bytes.data(), v.bytes.size(), false);
    expect_error([&] { open_volume(p, {}); }, p, {"magic"});
    o.ndim = 9;
    h = nifti_header(v.dims, DT_UINT16, 16, o);
    write_nifti_bytes(p, h, v.bytes.data(), v.bytes.size(), false);
    expect_error([&] { open_volume(p, {}); }, p, {"dim[0]"});
  }
  {  // truncated data, plain (at open) and gzip (while streaming)
    std::string p = dir / "cut.nii";
    write_nifti(p, v, {});
    truncate_file(p, 352 + 100);
    expect_error([&] { open_volume(p, {}); }, p, {"truncated"});
    std::string q = dir / "cut.nii.gz";
    auto bytes = read_file(p);
    auto gz = gzip_bytes(bytes.data(), bytes.size());
    write_file(q, gz.data(), gz.size());
    expect_error([&] { open_and_read(q); }, q, {"truncated"});
  }
  {  // 4D
    NiftiOptions o;
    o.ndim = 4;
    o.dim4 = 2;
    std::string p = dir / "four.nii";
    auto h = nifti_header(v.dims, DT_UINT16, 16, o);
    std::vector<unsigned char> two(v.bytes);
    two.insert(two.end(), v.bytes.begin(), v.bytes.end());
    write_nifti_bytes(p, h, two.data(), two.size(), false);
    expect_error([&] { open_volume(p, {}); }, p, {"4D"});
  }
  {  // unsupported datatype named
    std::string p = dir / "c64.nii";
    auto h = nifti_header(v.dims, DT_COMPLEX64, 64, {});
    std::vector<unsigned char> data(v.voxels() * 8);
    write_nifti_bytes(p, h, data.data(), data.size(), false);
    expect_error([&] { open_volume(p, {}); }, p, {"COMPLEX64"});
    std::string q = dir / "i8.nii";
    h = nifti_header(v.dims, DT_INT8, 8, {});
    write_nifti_bytes(q, h, data.data(), v.voxels(), false);
    expect_error([&] { open_volume(q, {}); }, q, {"INT8"});
  }
}

// ---------------------------------------------------------------- TIFF

class TiffTypes : public testing::TestWithParam<DType> {};
INSTANTIATE_TEST_SUITE_P(All, TiffTypes, testing::ValuesIn(kAllTypes), type_label);

TEST_P(TiffTypes, MultiPageFile) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 41);
  std::string p = dir / "stack.tif";
  write_tiff_pages(p, tiff_pages_of(v));
  auto r = open_volume(p, {});
  expect_volume(*r, v, {1, 1, 1});
}

TEST_P(TiffTypes, FolderOfSinglePages) {
  TempDir dir;
  auto v = make_volume(kOdd, GetParam(), 43);
  std::string d = dir / "slices";
  write_tiff_folder(d, v);
  write_file(dir / "slices/notes.txt", "not a slice");
  auto r = open_volume(d, {});
  expect_volume(*r, v, {1, 1, 1});
}

TEST_P(TiffTypes, CompressedTiledAndBigEndian) {
  TempDir dir;
  auto v = make_volume({37, 21, 3}, GetParam(), 45);
  TiffWriteOptions lzw;
  lzw.compression = COMPRESSION_LZW;
  lzw.rows_per_strip = 4;
  TiffWriteOptions zip;
  zip.compression = COMPRESSION_ADOBE_DEFLATE;
  zip.tile = 16;
  TiffWriteOptions big;
  big.big_endian = true;
  big.rows_per_strip = 21;
  int k = 0;
  for (const auto* o : {&lzw, &zip, &big}) {
    std::string p = dir / ("c" + std::to_string(k++) + ".tiff");
    write_tiff_pages(p, tiff_pages_of(v), *o);
    SCOPED_TRACE(p);
    auto r = open_volume(p, {});
    expect_volume(*r, v, {1, 1, 1});
  }
}

TEST(Tiff, FolderSortsNamesNaturally) {
  TempDir dir;
  auto v = make_volume({4, 3, 12}, DType::U8, 47);
  std::string d = dir / "unpadded";
  write_tiff_folder(d, v, 1, "img");  // img0 .. img11: img10 must come after img9
  auto r = open_volume(d, {});
  expect_volume(*r, v, {1, 1, 1});
}

TEST(Tiff, ImageJSpacing) {
  TempDir dir;
  auto v = make_volume({5, 4, 3}, DType::U16, 49);
  TiffWriteOptions o;
  o.description = "ImageJ=1.54f\nimages=3\nslices=3\nunit=micron\nspacing=2.5\nloop=false\n";
  o.xres = 2;  // pixels per unit: 0.5 units per pixel
  o.yres = 4;
  std::string p = dir / "ij.tif";
  write_tiff_pages(p, tiff_pages_of(v), o);
  auto r = open_volume(p, {});
  expect_volume(*r, v, {0.5, 0.25, 2.5});
}

TEST(Tiff, ReadsPagesOutOfOrder) {
  TempDir dir;
  auto v = make_volume({6, 5, 7}, DType::F32, 51);
  std::string p = dir / "s.tif";
  write_tiff_pages(p, tiff_pages_of(v));
  auto r = open_volume(p, {});
  std::vector<unsigned char> s(6 * 5 * 4);
  for (int z : {5, 2, 3, 6, 0}) {
    r->read_slices(z, 1, s.data());
    EXPECT_EQ(0, std::memcmp(s.data(), v.slice(z), s.size())) << "page " << z;
  }
}

TEST(Tiff, BadInputs) {
  TempDir dir;
  auto v = make_volume({6, 5, 4}, DType::U16, 2);
  {  // not a TIFF
    std::string p = dir / "junk.tif";
    write_file(p, std::string(300, 'j'));
    expect_error([&] { open_volume(p, {}); }, p);
  }
  {  // page of another size
    auto small = make_volume({5, 5, 1}, DType::U16, 3);
    auto pages = tiff_pages_of(v);
    pages[2] = tiff_pages_of(small)[0];
    std::string p = dir / "mixed.tif";
    write_tiff_pages(p, pages);
    expect_error([&] { open_volume(p, {}); }, p, {"page 3", "5x5", "6x5"});
  }
  {  // folder with a page of another type
    std::string d = dir / "mixed";
    write_tiff_folder(d, v);
    auto other = make_volume({6, 5, 1}, DType::U8, 3);
    std::string odd = (std::filesystem::path(d) / "slice_002.tif").string();
    write_tiff_pages(odd, tiff_pages_of(other));
    expect_error([&] { open_volume(d, {}); }, odd, {"uint8", "uint16"});
  }
  {  // RGB
    std::string p = dir / "rgb.tif";
    TIFF* t = TIFFOpen(p.c_str(), "w");
    ASSERT_TRUE(t);
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, 2u);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, 2u);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, uint16_t(8));
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, uint16_t(3));
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
    TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    unsigned char row[6] = {1, 2, 3, 4, 5, 6};
    TIFFWriteScanline(t, row, 0, 0);
    TIFFWriteScanline(t, row, 1, 0);
    TIFFClose(t);
    expect_error([&] { open_volume(p, {}); }, p, {"3 samples per pixel"});
  }
  {  // 32-bit integer samples
    std::vector<uint32_t> px(6, 7);
    std::string p = dir / "u32.tif";
    write_tiff_pages(p, {{3, 2, 32, SAMPLEFORMAT_UINT, reinterpret_cast<unsigned char*>(px.data())}});
    expect_error([&] { open_volume(p, {}); }, p, {"32-bit unsigned"});
  }
  {  // truncated file: the strips are gone
    std::string p = dir / "cut.tif";
    TiffWriteOptions o;
    o.rows_per_strip = 5;
    write_tiff_pages(p, tiff_pages_of(v), o);
    // The first strip begins right after the 8-byte header; cut inside it.
    truncate_file(p, 8 + 20);
    expect_error([&] { open_and_read(p); }, p);
  }
  {  // empty folder
    std::string d = dir / "empty";
    std::filesystem::create_directories(d);
    expect_error([&] { open_volume(d, {}); }, d, {"no .tif"});
  }
}

// ---------------------------------------------------------------- streaming

namespace {

long max_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024;
}

// Reads the volume in 8-slice slabs into one reused buffer; the reader itself must not hold the
// volume, so the peak grows by about a slab, far below the volume's size.
void expect_streamed(const std::string& path, const RawOptions& raw, long volume_mib) {
  auto r = open_volume(path, raw);
  const auto& d = r->info().dims;
  const int64_t slab = 8;
  std::vector<unsigned char> buf(size_t(d[0] * d[1] * slab) * dtype_size(r->info().dtype));
  long before = max_rss_mib();
  uint64_t sum = 0;
  for (int64_t z = 0; z < d[2]; z += slab) {
    r->read_slices(z, std::min(slab, d[2] - z), buf.data());
    sum += buf[buf.size() / 2];
  }
  EXPECT_EQ(sum, 0u);
  long grew = max_rss_mib() - before;
  EXPECT_LT(grew, volume_mib / 4) << "peak RSS grew by " << grew << " MiB reading " << volume_mib << " MiB";
}

}  // namespace

TEST(Streaming, RawVolumeIsReadSlabBySlab) {
  TempDir dir;
  std::string p = dir / "big.raw";
  write_file(p, "");
  std::filesystem::resize_file(p, 512ull << 20);  // sparse: zeros without disk
  RawOptions o;
  o.dims = Dims3{1024, 1024, 256};
  o.dtype = DType::U16;
  expect_streamed(p, o, 512);
}

TEST(Streaming, GzipNiftiIsReadSlabBySlab) {
  TempDir dir;
  std::string p = dir / "big.nii.gz";
  const Dims3 d{1024, 512, 256};  // 256 MiB of uint16 zeros, written through zlib in pieces
  auto h = nifti_header(d, DT_UINT16, 16, {});
  gzFile gz = gzopen(p.c_str(), "wb1");
  ASSERT_TRUE(gz);
  std::vector<unsigned char> head(352, 0);
  std::memcpy(head.data(), &h, sizeof h);
  gzwrite(gz, head.data(), unsigned(head.size()));
  std::vector<unsigned char> zeros(1 << 20, 0);
  for (int i = 0; i < 256; ++i) gzwrite(gz, zeros.data(), unsigned(zeros.size()));
  gzclose(gz);
  expect_streamed(p, {}, 256);
}
