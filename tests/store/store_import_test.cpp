#include <sys/resource.h>
#include <sys/wait.h>

#include <fstream>

#include "store/import_temp.h"
#include "store/importer.h"
#include "store/store.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

// Generates its voxels on the fly, so the test itself holds no volume.
class SyntheticReader : public VolumeReader {
 public:
  SyntheticReader(Dims3 dims, int64_t fail_at = -1) : fail_at_(fail_at) {
    info_.dims = dims;
    info_.dtype = DType::U8;
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override {
    auto* p = static_cast<uint8_t*>(out);
    for (int64_t z = z0; z < z0 + n; ++z) {
      if (z == fail_at_) throw Error("synthetic: read error at slice " + std::to_string(z));
      for (int64_t y = 0; y < info_.dims[1]; ++y)
        for (int64_t x = 0; x < info_.dims[0]; ++x) *p++ = value(x, y, z);
    }
  }
  static uint8_t value(int64_t x, int64_t y, int64_t z) {
    return uint8_t((x * 7 + y * 13 + z * 3 + ((x ^ y ^ z) & 31)) & 255);
  }

 private:
  VolumeInfo info_;
  int64_t fail_at_;
};

long rss_kb() {
  std::ifstream f("/proc/self/statm");
  long pages_total = 0, pages_rss = 0;
  f >> pages_total >> pages_rss;
  return pages_rss * (sysconf(_SC_PAGESIZE) / 1024);
}

}  // namespace

TEST(StoreImport, FailedImportLeavesNothingBehind) {
  TempDir dir;
  SyntheticReader r({64, 64, 64}, 40);
  ImportOptions o;
  o.brick = 16;
  o.progress = false;
  std::string out = dir.file("f.glstore");
  EXPECT_THROW(import_volume(r, o, out), Error);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path));
  // An existing store of that name stays as it was.
  SyntheticReader ok({20, 20, 20});
  import_volume(ok, o, out);
  auto before = std::filesystem::file_size(out);
  EXPECT_THROW(import_volume(r, o, out), Error);
  EXPECT_EQ(std::filesystem::file_size(out), before);
  EXPECT_FALSE(std::filesystem::exists(import_temp_path(out)));
  EXPECT_NO_THROW(Store s(out));
}

TEST(StoreImport, BadOptionsAreUsageErrors) {
  TempDir dir;
  SyntheticReader r({20, 20, 20});
  ImportOptions o;
  o.progress = false;
  o.brick = 48;
  EXPECT_THROW(import_volume(r, o, dir.file("a.glstore")), UsageError);
  o.brick = 512;
  EXPECT_THROW(import_volume(r, o, dir.file("a.glstore")), UsageError);
  o.brick = 16;
  o.compression = "gzip";
  EXPECT_THROW(import_volume(r, o, dir.file("a.glstore")), UsageError);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path));
  EXPECT_THROW(import_volume(r, ImportOptions{}, dir.file("no/such/dir/a.glstore")), Error);
}

// Peak memory grows with a slab of bricks, not with the volume: a 512^3 uint8 volume (128 MiB)
// imports in a child process whose resident set grows by far less.
TEST(StoreImport, StreamsWithBoundedMemory) {
  TempDir dir;
  std::string out = dir.file("big.glstore");
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(fds[0]);
    long base = rss_kb();
    SyntheticReader r({512, 512, 512});
    ImportOptions o;
    o.brick = 32;
    o.threads = 2;
    o.progress = false;
    long result[2] = {-1, -1};
    try {
      import_volume(r, o, out);
      struct rusage ru {};
      getrusage(RUSAGE_SELF, &ru);
      result[0] = base;
      result[1] = ru.ru_maxrss;
    } catch (...) {
    }
    ssize_t w = write(fds[1], result, sizeof result);
    _exit(w == sizeof result ? 0 : 1);
  }
  close(fds[1]);
  long result[2] = {0, 0};
  ASSERT_EQ(read(fds[0], result, sizeof result), ssize_t(sizeof result));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_GE(result[0], 0) << "import failed in the child";
  long growth_mb = (result[1] - result[0]) / 1024;
  RecordProperty("rss_growth_mb", int(growth_mb));
  std::printf("import of 512^3 uint8: peak RSS grew by %ld MiB\n", growth_mb);
  EXPECT_LT(growth_mb, 48) << "peak RSS grew by " << growth_mb << " MiB for a 128 MiB volume";
  // Spot-check the store against the generator.
  auto src = open_source(out);
  std::vector<uint8_t> box(8 * 8 * 8);
  src->read_box(0, {300, 200, 500}, {308, 208, 508}, box.data());
  size_t o = 0;
  for (int64_t z = 500; z < 508; ++z)
    for (int64_t y = 200; y < 208; ++y)
      for (int64_t x = 300; x < 308; ++x) ASSERT_EQ(box[o++], SyntheticReader::value(x, y, z));
}
