// The store commands through the real executable: import, info, extract, bench import, and
// their exit statuses on bad input.
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "store/store_test_util.h"
#include "test_paths.h"

using namespace gridleap;
using namespace gltest;

namespace {

struct Result {
  int rc = -1;
  std::string out, err;
};

Result gl(const std::string& args, const TempDir& dir) {
  std::string o = dir.file(".out"), e = dir.file(".err");
  std::string cmd = std::string(gridleap::test::gridleap_bin()) + " " + args + " >" + o + " 2>" + e;
  int st = std::system(cmd.c_str());
  Result r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  std::ifstream fo(o), fe(e);
  r.out.assign(std::istreambuf_iterator<char>(fo), {});
  r.err.assign(std::istreambuf_iterator<char>(fe), {});
  std::filesystem::remove(o);
  std::filesystem::remove(e);
  return r;
}

std::string read_file(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void write_file(const std::string& p, const std::vector<uint8_t>& d) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(d.data()), std::streamsize(d.size()));
}

}  // namespace

TEST(StoreCli, ImportInfoExtractRaw) {
  TempDir dir;
  Vol v = random_volume(DType::U16, {45, 30, 20}, 77);
  write_file(dir.file("v.raw"), v.data);
  auto r = gl("import " + dir.file("v.raw") + " -o " + dir.file("v.glstore") +
                  " --dims 45,30,20 --dtype uint16 --spacing 1,1,2 --brick 16 --ghost 2 --compress zstd --threads 2",
              dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  r = gl("info " + dir.file("v.glstore"), dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["dims"], nlohmann::json({45, 30, 20}));
  EXPECT_EQ(j["dtype"], "uint16");
  EXPECT_EQ(j["spacing"], nlohmann::json({1.0, 1.0, 2.0}));
  EXPECT_EQ(j["brick"], 16);
  EXPECT_EQ(j["ghost"], 2);
  EXPECT_EQ(j["compression"], "zstd");
  EXPECT_EQ(j["file_size"].get<uint64_t>(), std::filesystem::file_size(dir.file("v.glstore")));
  double lo = 1e9, hi = -1e9;
  for (size_t i = 0; i < v.count(); ++i) {
    lo = std::min(lo, load_voxel(v.data.data(), v.dtype, i));
    hi = std::max(hi, load_voxel(v.data.data(), v.dtype, i));
  }
  EXPECT_EQ(j["value_range"], nlohmann::json({lo, hi}));
  auto levels = naive_levels(v, {1, 1, 2}, 16);
  ASSERT_EQ(j["levels"].size(), levels.size());
  double stored = 0, real = 0;
  for (size_t L = 0; L < levels.size(); ++L) {
    Dims3 d = levels[L].dims;
    EXPECT_EQ(j["levels"][L]["dims"], nlohmann::json(d));
    EXPECT_EQ(j["levels"][L]["bricks"], brick_count(d, 16));
    for (int64_t z = 0; z < d[2]; z += 16)
      for (int64_t y = 0; y < d[1]; y += 16)
        for (int64_t x = 0; x < d[0]; x += 16)
          stored += double((std::min<int64_t>(16, d[0] - x) + 4) * (std::min<int64_t>(16, d[1] - y) + 4) *
                           (std::min<int64_t>(16, d[2] - z) + 4));
    real += double(d[0] * d[1] * d[2]);
  }
  EXPECT_NEAR(j["ghost_overhead_percent"].get<double>(), 100 * (stored / real - 1), 1e-9);

  for (size_t L = 0; L < levels.size(); ++L) {
    r = gl("extract " + dir.file("v.glstore") + " --level " + std::to_string(L) + " -o " + dir.file("l.raw"), dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    auto got = read_file(dir.file("l.raw"));
    ASSERT_EQ(got.size(), levels[L].data.size());
    EXPECT_EQ(0, std::memcmp(got.data(), levels[L].data.data(), got.size())) << "level " << L;
  }
  r = gl("extract " + dir.file("v.glstore") + " --level 0 --box 3,4,5,40,29,19 -o " + dir.file("b.raw"), dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  auto got = read_file(dir.file("b.raw"));
  ASSERT_EQ(got.size(), size_t(37 * 25 * 14 * 2));
  size_t o = 0;
  for (int64_t z = 5; z < 19; ++z)
    for (int64_t y = 4; y < 29; ++y)
      for (int64_t x = 3; x < 40; ++x, ++o) ASSERT_EQ(load_voxel(got.data(), DType::U16, o), v.at(x, y, z));
}

TEST(StoreCli, ProceduralInfoAndExtract) {
  TempDir dir;
  auto r = gl("info 'procedural:mandelbulb?size=300'", dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["dims"], nlohmann::json({300, 300, 300}));
  EXPECT_EQ(j["dtype"], "uint8");
  EXPECT_EQ(j["value_range"], nlohmann::json({0, 255}));
  EXPECT_EQ(j["levels"].size(), 4u);  // 300, 150, 75, 38
  r = gl("extract 'procedural:marschner-lobb?size=40' --level 0 --box 0,0,0,4,4,4 -o " + dir.file("m.raw"), dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(std::filesystem::file_size(dir.file("m.raw")), 4u * 4 * 4 * 4);
}

TEST(StoreCli, BadInputExitStatuses) {
  TempDir dir;
  Vol v = random_volume(DType::U8, {40, 40, 40}, 5);
  write_file(dir.file("v.raw"), v.data);
  std::string raw = dir.file("v.raw") + " --dims 40,40,40 --dtype uint8";
  auto r = gl("import " + raw + " -o " + dir.file("a.glstore") + " --brick 48", dir);
  EXPECT_EQ(r.rc, 2) << r.err;
  r = gl("import " + raw + " -o " + dir.file("a.glstore") + " --compress gzip", dir);
  EXPECT_EQ(r.rc, 2) << r.err;
  r = gl("import " + raw + " -o " + dir.file("a.glstore") + " --brick 16", dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  std::string s = dir.file("a.glstore");
  r = gl("extract " + s + " --level 0 --box 0,0,0,41,1,1 -o " + dir.file("x.raw"), dir);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("gridleap extract: --box"), std::string::npos) << r.err;
  r = gl("extract " + s + " --level 0 --box 1,2,3 -o " + dir.file("x.raw"), dir);
  EXPECT_EQ(r.rc, 2);
  r = gl("extract " + s + " --level 9 -o " + dir.file("x.raw"), dir);
  EXPECT_EQ(r.rc, 2);
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.raw")));
  r = gl("info " + dir.file("missing.glstore"), dir);
  EXPECT_EQ(r.rc, 1);
  EXPECT_EQ(r.err, "gridleap info: " + dir.file("missing.glstore") + ": cannot open store: No such file or directory\n");
  r = gl("info 'procedural:nothing?size=3'", dir);
  EXPECT_EQ(r.rc, 2);
  // Flip one byte in the middle of the first brick's compressed data (right after the header).
  {
    std::fstream f(s, std::ios::in | std::ios::out | std::ios::binary);
    uint32_t cap = 0;
    f.seekg(12);
    f.read(reinterpret_cast<char*>(&cap), 4);
    f.seekg(16 + cap + 10);
    char c;
    f.read(&c, 1);
    c = char(~c);
    f.seekp(16 + cap + 10);
    f.write(&c, 1);
  }
  r = gl("extract " + s + " --level 0 -o " + dir.file("x.raw"), dir);
  EXPECT_EQ(r.rc, 1);
  EXPECT_EQ(r.err, "gridleap extract: " + s + ": brick (level 0, 0,0,0) checksum mismatch\n");
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.raw")));
  std::filesystem::resize_file(s, std::filesystem::file_size(s) - 7);
  r = gl("info " + s, dir);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find(s + ": truncated"), std::string::npos) << r.err;
}

TEST(StoreCli, InterruptedImportLeavesNothing) {
  TempDir dir;
  std::string out = dir.file("i.glstore");
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(gridleap::test::gridleap_bin(), gridleap::test::gridleap_bin(), "import", "procedural:mandelbulb?size=1024", "-o", out.c_str(), "--threads",
          "1", "-q", (char*)nullptr);
    _exit(127);
  }
  std::string partial = out + "." + std::to_string(pid) + ".partial";
  auto t0 = std::chrono::steady_clock::now();
  while (!std::filesystem::exists(partial) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(std::filesystem::exists(partial));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, SIGINT);
  int st = 0;
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGINT);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path));
}

TEST(StoreCli, BenchImportPrintsFigures) {
  TempDir dir;
  auto r = gl("bench import --synthetic 64 --brick-sizes 16,32 --threads 2 --work " + dir.path.string(), dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["results"].size(), 2u);
  EXPECT_EQ(j["input_bytes"], 64 * 64 * 64);
  auto& a = j["results"][0];
  auto& b = j["results"][1];
  EXPECT_EQ(a["brick"], 16);
  // 16^3 bricks with one ghost each side store (18/16)^3 - 1 = 42 % more at level 0.
  EXPECT_GT(a["ghost_overhead_percent"].get<double>(), b["ghost_overhead_percent"].get<double>());
  EXPECT_GT(a["ghost_overhead_percent"].get<double>(), 40.0);
  for (auto& x : j["results"]) {
    EXPECT_GT(x["mb_per_s"].get<double>(), 0);
    EXPECT_GT(x["peak_rss_mb"].get<double>(), 0);
    EXPECT_GT(x["output_bytes"].get<double>(), 0);
  }
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path), {}), 0);
}
