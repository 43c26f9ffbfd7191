// `gridleap import` on bad inputs: exit status 1 (2 for usage errors), one stderr line naming
// the file, and no store (nor any temporary of it) left behind.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "../store/test_formats.h"
#include "cli_test_util.h"

using namespace testfmt;
using gridleap::DType;

namespace {

using gltest::Run;

Run run_gridleap(const TempDir& dir, std::vector<std::string> args) { return gltest::run_gridleap(dir.path(), args); }

// Runs `gridleap import INPUT -o OUT/store ARGS...` and checks status, message and leftovers.
void expect_import_fails(const std::string& input, std::vector<std::string> extra, int status,
                         const std::string& named, std::vector<std::string> parts = {}) {
  TempDir run_dir;
  std::string out_dir = run_dir / "out";
  std::filesystem::create_directories(out_dir);
  std::string store = (std::filesystem::path(out_dir) / "vol.glstore").string();
  std::vector<std::string> args = {"import", input, "-o", store, "--brick", "16", "-q"};
  args.insert(args.end(), extra.begin(), extra.end());
  Run r = run_gridleap(run_dir, args);
  SCOPED_TRACE(input + " -> " + r.err);
  EXPECT_EQ(r.status, status);
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line";
  EXPECT_EQ(r.err.rfind("gridleap import: ", 0), 0u);
  EXPECT_NE(r.err.find(named), std::string::npos);
  for (auto& p : parts) EXPECT_NE(r.err.find(p), std::string::npos) << p;
  EXPECT_FALSE(std::filesystem::exists(store));
  std::vector<std::string> left;
  for (auto& e : std::filesystem::directory_iterator(out_dir)) left.push_back(e.path().filename().string());
  EXPECT_TRUE(left.empty()) << "left behind: " << (left.empty() ? "" : left[0]);
}

}  // namespace

TEST(ImportErrors, MissingFile) {
  TempDir d;
  expect_import_fails(d / "absent.nii", {}, 1, "absent.nii");
}

TEST(ImportErrors, RawWrongSize) {
  TempDir d;
  std::string p = d / "v.raw";
  write_raw(p, make_volume({8, 8, 8}, DType::U8));
  expect_import_fails(p, {"--dims", "8,8,9", "--dtype", "uint8"}, 1, p, {"512", "576"});
}

TEST(ImportErrors, UnknownDtypeIsUsage) {
  TempDir d;
  std::string p = d / "v.raw";
  write_raw(p, make_volume({8, 8, 8}, DType::U8));
  expect_import_fails(p, {"--dims", "8,8,8", "--dtype", "int32"}, 2, "int32");
}

TEST(ImportErrors, RawWithoutDimsIsUsage) {
  TempDir d;
  std::string p = d / "v.raw";
  write_raw(p, make_volume({8, 8, 8}, DType::U8));
  expect_import_fails(p, {"--dtype", "uint8"}, 2, p);
}

TEST(ImportErrors, NrrdMalformedAndTruncated) {
  TempDir d;
  std::string p = d / "bad.nrrd";
  write_file(p, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4\nencoding: raw\n\n");
  expect_import_fails(p, {}, 1, p);
  auto v = make_volume({20, 20, 20}, DType::U16);
  std::string q = d / "cut.nrrd";
  write_nrrd(q, v, {});
  std::filesystem::resize_file(q, std::filesystem::file_size(q) - 100);
  expect_import_fails(q, {}, 1, q, {"truncated"});
}

TEST(ImportErrors, TruncatedGzipFoundMidImport) {
  // The header is fine; the data run out while streaming, after some bricks were written.
  TempDir d;
  auto v = make_volume({40, 40, 40}, DType::U16);
  NrrdOptions o;
  o.gzip = true;
  o.detached = true;
  std::string p = d / "gz.nhdr";
  std::string dp = write_nrrd(p, v, o);
  std::filesystem::resize_file(dp, std::filesystem::file_size(dp) * 3 / 4);
  expect_import_fails(p, {}, 1, dp, {"truncated"});
  std::string n = d / "cut.nii.gz";
  NiftiOptions no;
  auto h = nifti_header(v.dims, DT_UINT16, 16, no);
  std::vector<unsigned char> file(352 + v.bytes.size());
  std::memcpy(file.data(), &h, sizeof h);
  std::memcpy(file.data() + 352, v.bytes.data(), v.bytes.size());
  file.resize(file.size() * 3 / 4);
  auto gz = gzip_bytes(file.data(), file.size());
  write_file(n, gz.data(), gz.size());
  expect_import_fails(n, {}, 1, n, {"truncated"});
}

TEST(ImportErrors, NiftiTruncatedHeader) {
  TempDir d;
  std::string p = d / "short.nii";
  write_file(p, std::string(200, '\0'));
  expect_import_fails(p, {}, 1, p, {"header"});
}

TEST(ImportErrors, TiffMismatchedPageAndJunk) {
  TempDir d;
  auto v = make_volume({9, 7, 4}, DType::U8);
  auto small = make_volume({9, 6, 1}, DType::U8, 2);
  auto pages = tiff_pages_of(v);
  pages[3] = tiff_pages_of(small)[0];
  std::string p = d / "mixed.tif";
  write_tiff_pages(p, pages);
  expect_import_fails(p, {}, 1, p, {"page 4"});
  std::string q = d / "junk.tiff";
  write_file(q, std::string(64, 'z'));
  expect_import_fails(q, {}, 1, q);
}
