// The HTTP transport against real servers on loopback: nginx serving a folder (bytes, Range
// reads, coalescing, info and a converged render equal to the local file's, 403, 404, the
// server killed mid-read) and a Python server that answers 503 (retries counted, then given up).
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "store/object_store.h"
#include "store/store.h"
#include "store_test_util.h"
#include "remote_servers.h"

using namespace gridleap;
using namespace gltest;

namespace {

std::vector<uint8_t> file_bytes(const std::string& p) {
  std::string s = slurp(p);
  return std::vector<uint8_t>(s.begin(), s.end());
}

// Each test gets a fresh folder with a store, served by nginx.
class HttpStore : public ::testing::Test {
 protected:
  void SetUp() override {
    store = make_test_store(data, "vol.glstore");
    std::filesystem::create_directories(data.path / "forbidden");
    std::filesystem::copy_file(store, data.file("forbidden/vol.glstore"));
    nginx = std::make_unique<Nginx>(data.path.string());
    if (!nginx->why_not.empty()) GTEST_SKIP() << nginx->why_not;
  }
  TempDir data, work;
  std::string store;
  std::unique_ptr<Nginx> nginx;
};

}  // namespace

TEST_F(HttpStore, BytesRangesAndCoalescing) {
  auto want = file_bytes(store);
  auto os = open_object_store(nginx->url(""));
  EXPECT_EQ(os->url("vol.glstore"), nginx->url("vol.glstore"));
  EXPECT_EQ(os->size("vol.glstore"), want.size());
  auto whole = os->get("vol.glstore");
  ASSERT_TRUE(whole);
  EXPECT_EQ(*whole, want);
  EXPECT_FALSE(os->get("missing.glstore"));
  EXPECT_EQ(os->get_range("moved.glstore", 5, 20), std::vector<uint8_t>(want.begin() + 5, want.begin() + 25));
  for (uint64_t off : {uint64_t(0), uint64_t(1), uint64_t(want.size() / 3), uint64_t(want.size() - 7)}) {
    auto got = os->get_range("vol.glstore", off, 7);
    EXPECT_EQ(got, std::vector<uint8_t>(want.begin() + long(off), want.begin() + long(off) + 7)) << off;
  }
  // Ten neighbouring ranges (out of order) and one far away: two requests, not eleven.
  std::vector<ObjectStore::Range> ranges;
  for (uint64_t i = 0; i < 10; ++i) ranges.push_back({(9 - i) * 100, 50});
  ranges.push_back({want.size() - 10, 10});
  uint64_t before = os->stats().requests;
  auto parts = os->get_ranges("vol.glstore", ranges);
  EXPECT_EQ(os->stats().requests - before, 2u);
  ASSERT_EQ(parts.size(), ranges.size());
  for (size_t i = 0; i < ranges.size(); ++i)
    EXPECT_EQ(parts[i], std::vector<uint8_t>(want.begin() + long(ranges[i].offset),
                                             want.begin() + long(ranges[i].offset + ranges[i].length)));
  auto st = os->stats();
  EXPECT_GT(st.bytes, want.size());
  EXPECT_EQ(st.retries, 0u);
  EXPECT_GT(st.latency_ms, 0.0);
  // Past the end: an error naming the URL, not a short buffer.
  std::string err = error_of([&] { os->get_range("vol.glstore", want.size() - 2, 10); });
  EXPECT_EQ(err.rfind(nginx->url("vol.glstore") + ": truncated", 0), 0u) << err;
  // The last bytes and the size in one request (a suffix Range); more than there is: all of it.
  before = os->stats().requests;
  auto tail = os->get_tail("vol.glstore", 33);
  EXPECT_EQ(os->stats().requests - before, 1u);
  EXPECT_EQ(tail.size, want.size());
  EXPECT_EQ(tail.bytes, std::vector<uint8_t>(want.end() - 33, want.end()));
  auto all = os->get_tail("vol.glstore", want.size() + 100);
  EXPECT_EQ(all.size, want.size());
  EXPECT_EQ(all.bytes, want);
  err = error_of([&] { os->get_tail("missing.glstore", 8); });
  EXPECT_EQ(err.rfind(nginx->url("missing.glstore") + ": not found", 0), 0u) << err;
}

TEST_F(HttpStore, InfoExtractAndRenderEqualTheLocalFile) {
  std::string url = nginx->url("vol.glstore");
  auto li = run_gridleap("info " + store, work), ri = run_gridleap("info " + url, work);
  ASSERT_EQ(li.rc, 0) << li.err;
  ASSERT_EQ(ri.rc, 0) << ri.err;
  auto lj = nlohmann::json::parse(li.out), rj = nlohmann::json::parse(ri.out);
  EXPECT_EQ(rj["id"], "vol");
  for (auto* j : {&lj, &rj}) j->erase("source");
  EXPECT_EQ(lj, rj);

  std::string box = " --level 1 --box 3,5,7,29,31,30";
  auto le = run_gridleap("extract " + store + box + " -o " + work.file("l.raw"), work);
  auto re = run_gridleap("extract " + url + box + " -o " + work.file("r.raw"), work);
  ASSERT_EQ(le.rc, 0) << le.err;
  ASSERT_EQ(re.rc, 0) << re.err;
  EXPECT_EQ(slurp(work.file("l.raw")), slurp(work.file("r.raw")));
  EXPECT_FALSE(slurp(work.file("l.raw")).empty());

  std::string args = " --engine reference --size 96x64 --stats ";
  auto lr = run_gridleap("render " + store + " -o " + work.file("l.png") + args + work.file("l.json"), work);
  auto rr = run_gridleap("render " + url + " -o " + work.file("r.png") + args + work.file("r.json"), work);
  ASSERT_EQ(lr.rc, 0) << lr.err;
  ASSERT_EQ(rr.rc, 0) << rr.err;
  EXPECT_EQ(slurp(work.file("l.png")), slurp(work.file("r.png")));
  auto stats = nlohmann::json::parse(slurp(work.file("r.json")));
  ASSERT_TRUE(stats.contains("transport")) << stats.dump();
  EXPECT_GT(stats["transport"]["requests"].get<uint64_t>(), 4u);
  EXPECT_GT(stats["transport"]["bytes"].get<uint64_t>(), 0u);
  EXPECT_FALSE(nlohmann::json::parse(slurp(work.file("l.json"))).contains("transport"));
}

TEST_F(HttpStore, VulkanRenderEqualsTheLocalFile) {
  std::string args = " --engine vulkan --size 96x64";
  auto lr = run_gridleap("render " + store + " -o " + work.file("l.png") + args, work);
  auto rr = run_gridleap("render " + nginx->url("vol.glstore") + " -o " + work.file("r.png") + args, work);
  ASSERT_EQ(lr.rc, 0) << lr.err;
  ASSERT_EQ(rr.rc, 0) << rr.err;
  EXPECT_EQ(slurp(work.file("l.png")), slurp(work.file("r.png")));
}

TEST_F(HttpStore, ReadingEveryBrickFetchesEachByteOnce) {
  StoreSource src(nginx->url("vol.glstore"), 64 << 20);
  const Store& st = src.store();
  uint64_t bricks_bytes = 0;
  for (auto& e : st.entries()) bricks_bytes += e.csize;
  uint64_t after_open = src.cache_stats().fetch_bytes;
  // Render bricks of 16 with ghosts touch up to 8 disk bricks each, on several threads at once.
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      std::vector<uint8_t> out(20 * 20 * 20);
      for (int level = 0; level < 3; ++level) {
        Dims3 g = st.grid(level);
        for (int64_t z = 0; z < g[2]; ++z)
          for (int64_t y = 0; y < g[1]; ++y)
            for (int64_t x = (t + y + z) % 4; x < g[0]; x += 4) src.read_brick(level, {x, y, z}, 16, 2, out.data());
      }
    });
  for (auto& t : threads) t.join();
  CacheStats cs = src.cache_stats();
  EXPECT_EQ(cs.misses, st.entries().size());
  EXPECT_LE(cs.fetch_bytes - after_open, bricks_bytes + bricks_bytes / 5);
  EXPECT_LT(cs.fetch_requests, 5 + st.entries().size());
  // Every voxel equals the local file's.
  StoreSource local(store, 64 << 20);
  std::vector<uint8_t> a(64 * 64 * 64), b(a.size());
  src.read_box(0, {0, 0, 0}, {64, 64, 64}, a.data());
  local.read_box(0, {0, 0, 0}, {64, 64, 64}, b.data());
  EXPECT_EQ(a, b);
}

TEST_F(HttpStore, ForbiddenAndMissingAreClearErrorsWithoutRetries) {
  auto os = open_object_store(nginx->url("forbidden/vol.glstore"));
  std::string err = error_of([&] { os->get(""); });
  EXPECT_EQ(err, nginx->url("forbidden/vol.glstore") + ": HTTP 403 Forbidden");
  EXPECT_EQ(os->stats().retries, 0u);
  EXPECT_EQ(os->stats().requests, 1u);

  err = error_of([&] { Store s(nginx->url("nope.glstore")); });
  EXPECT_EQ(err, nginx->url("nope.glstore") + ": not found (HTTP 404 Not Found)");

  auto r = run_gridleap("info " + nginx->url("forbidden/vol.glstore"), work);
  EXPECT_EQ(r.rc, 1);
  EXPECT_EQ(r.err, "gridleap info: " + nginx->url("forbidden/vol.glstore") + ": HTTP 403 Forbidden\n");
}

TEST_F(HttpStore, CredentialsInTheUrlAreNeverShown) {
  std::string url = "http://reader:hunter2@127.0.0.1:" + std::to_string(nginx->port) + "/nope.glstore";
  std::string err = error_of([&] { Store s(url); });
  EXPECT_EQ(err.find("hunter2"), std::string::npos) << err;
  EXPECT_EQ(err.rfind(nginx->url("nope.glstore") + ": not found", 0), 0u) << err;
  auto os = open_object_store(url + "?X-Amz-Signature=abc");
  EXPECT_EQ(os->url(""), nginx->url("nope.glstore"));
}

TEST_F(HttpStore, ServerDownMidReadRetriesThenFails) {
  StoreSource src(nginx->url("vol.glstore"), 64 << 20);
  std::vector<uint8_t> brick(16 * 16 * 16);
  src.read_brick(0, {0, 0, 0}, 16, 0, brick.data());
  nginx->proc.stop();
  auto t0 = std::chrono::steady_clock::now();
  std::string err = error_of([&] { src.read_brick(0, {3, 3, 3}, 16, 0, brick.data()); });
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(err.rfind(nginx->url("vol.glstore") + ": Couldn't connect to server", 0), 0u) << err;
  EXPECT_NE(err.find("after 4 attempts"), std::string::npos) << err;
  EXPECT_LT(s, 10.0);
  CacheStats cs = src.cache_stats();
  EXPECT_EQ(cs.fetch_retries, 3u);
}

TEST(HttpFlaky, RetriesOn503ThenSucceeds) {
  TempDir data;
  std::string store = make_test_store(data, "vol.glstore");
  FlakyServer srv(data.path.string(), 2);
  if (!srv.why_not.empty()) GTEST_SKIP() << srv.why_not;
  auto want = file_bytes(store);
  auto os = open_object_store(srv.url("vol.glstore"));
  EXPECT_EQ(os->get_range("", 100, 64), std::vector<uint8_t>(want.begin() + 100, want.begin() + 164));
  auto st = os->stats();
  EXPECT_EQ(st.retries, 2u);
  EXPECT_EQ(st.requests, 3u);
  EXPECT_EQ(st.errors, 0u);
  // Whole renders work through it too: the store opens and reads its bricks.
  StoreSource src(srv.url("vol.glstore"), 64 << 20);
  EXPECT_EQ(src.info().dims, (Dims3{64, 64, 64}));
}

TEST(HttpFlaky, GivesUpAfterTheLastAttempt) {
  TempDir data;
  make_test_store(data, "vol.glstore");
  FlakyServer srv(data.path.string(), 1000);
  if (!srv.why_not.empty()) GTEST_SKIP() << srv.why_not;
  auto os = open_object_store(srv.url("vol.glstore"));
  std::string err = error_of([&] { os->get_range("", 0, 10); });
  EXPECT_EQ(err, srv.url("vol.glstore") + ": HTTP 503 Service Unavailable after 4 attempts");
  EXPECT_EQ(os->stats().retries, 3u);
  EXPECT_EQ(os->stats().errors, 1u);
}

TEST_F(HttpStore, FetchAheadBringsAListsDiskBricksInAFewRequests) {
  StoreSource src(nginx->url("vol.glstore"), 64 << 20);
  StoreSource local(store, 64 << 20);
  const Store& st = src.store();
  // Every render brick of 16 (2 ghosts) of level 0: each touches several disk bricks.
  std::vector<std::pair<int, Dims3>> list;
  Dims3 g = brick_grid(st.header().levels[0].dims, 16);
  for (int64_t z = 0; z < g[2]; ++z)
    for (int64_t y = 0; y < g[1]; ++y)
      for (int64_t x = 0; x < g[0]; ++x) list.push_back({0, {x, y, z}});
  size_t disk0 = 0;
  for (auto& e : st.entries()) disk0 += e.level == 0;
  ASSERT_GT(disk0, 2u);
  uint64_t before = src.cache_stats().fetch_requests;
  src.fetch_ahead(list, 16, 2);
  uint64_t ahead = src.cache_stats().fetch_requests - before;
  EXPECT_GE(ahead, 1u);
  EXPECT_LT(ahead, disk0);  // coalesced, not one per disk brick
  EXPECT_GE(src.cache_stats().misses, disk0);  // with the bricks stored between them
  // The reads that follow fetch nothing more, and read what the local file holds.
  std::vector<uint8_t> a(20 * 20 * 20), b(a.size());
  for (auto& [level, bk] : list) {
    src.read_brick(level, bk, 16, 2, a.data());
    local.read_brick(level, bk, 16, 2, b.data());
    ASSERT_EQ(a, b);
  }
  EXPECT_EQ(src.cache_stats().fetch_requests - before, ahead);
  // Local files need no help: nothing is read ahead.
  local.fetch_ahead(list, 16, 2);
  EXPECT_EQ(local.cache_stats().misses, disk0);  // from the reads above, not more
}
