// The local disk cache of fetched chunks: bounded in bytes with least-recently-used eviction,
// written atomically (nothing left in its tmp folder), indexed again after a restart, damaged
// entries read as misses; and through nginx, a second reader of the same store or OME-Zarr
// export fetches only the metadata while every voxel stays the same.
#include <stdlib.h>

#include <filesystem>

#include "remote_servers.h"
#include "store/chunk_cache.h"
#include "store/store.h"
#include "store/transport_figures.h"
#include "store/zarr_source.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;
namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> payload(size_t n, uint8_t seed) {
  std::vector<uint8_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = uint8_t(seed + i * 7);
  return v;
}

// Bytes of the entry files under dir, as the file system counts them.
uint64_t folder_bytes(const fs::path& dir, size_t* files = nullptr) {
  uint64_t b = 0;
  size_t n = 0;
  for (auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".chunk") {
      b += e.file_size();
      ++n;
    }
  if (files) *files = n;
  return b;
}

}  // namespace

TEST(ChunkCache, BoundedLeastRecentlyUsedAndWrittenAtomically) {
  TempDir d;
  DiskChunkCache c(d.file("cache"), 10000);
  for (int i = 1; i <= 3; ++i) c.put("k" + std::to_string(i), payload(3000, uint8_t(i)));
  ASSERT_TRUE(c.get("k1"));  // k1 is now the most recently used
  c.put("k4", payload(3000, 4));
  EXPECT_EQ(c.get("k1"), payload(3000, 1));
  EXPECT_FALSE(c.get("k2"));  // the least recently used went
  EXPECT_EQ(c.get("k3"), payload(3000, 3));
  EXPECT_EQ(c.get("k4"), payload(3000, 4));
  auto st = c.stats();
  EXPECT_EQ(st.entries, 3u);
  EXPECT_EQ(st.evictions, 1u);
  size_t files = 0;
  EXPECT_EQ(folder_bytes(d.file("cache"), &files), st.bytes);
  EXPECT_EQ(files, 3u);
  EXPECT_LE(st.bytes, 10000u);
  c.put("huge", payload(20000, 9));  // larger than the bound: not kept, nothing evicted
  EXPECT_FALSE(c.get("huge"));
  EXPECT_EQ(c.stats().entries, 3u);
  EXPECT_TRUE(fs::is_empty(d.file("cache/tmp")));
}

TEST(ChunkCache, RestartFindsTheEntriesAndDamagedOnesAreMisses) {
  TempDir d;
  {
    DiskChunkCache c(d.file("cache"), 1 << 20);
    for (int i = 0; i < 4; ++i) c.put("key/" + std::to_string(i), payload(500 + i, uint8_t(i)));
  }
  std::ofstream(d.file("cache/tmp/999.0")) << "an interrupted write";
  DiskChunkCache c(d.file("cache"), 1 << 20);
  EXPECT_EQ(c.stats().entries, 4u);
  EXPECT_TRUE(fs::is_empty(d.file("cache/tmp")));
  EXPECT_EQ(c.get("key/2"), payload(502, 2));
  fs::resize_file(c.path_of("key/0"), fs::file_size(c.path_of("key/0")) - 1);
  EXPECT_FALSE(c.get("key/0"));
  fs::copy_file(c.path_of("key/1"), c.path_of("key/3"), fs::copy_options::overwrite_existing);
  EXPECT_FALSE(c.get("key/3"));  // the file holds another key
  EXPECT_EQ(c.get("key/1"), payload(501, 1));
  // A bound smaller than what is there: the oldest go at start-up.
  DiskChunkCache small(d.file("cache"), 1100);
  EXPECT_LE(folder_bytes(d.file("cache")), 1100u);
}

TEST(ChunkCache, SecondReaderOverHttpFetchesOnlyMetadata) {
  TempDir data, work;
  std::string store = make_test_store(data, "vol.glstore");
  auto r = run_gridleap("export " + store + " -o " + data.file("v.ome.zarr") + " --zarr-version 3 --chunk 16 --shard 32", data);
  ASSERT_EQ(r.rc, 0) << r.err;
  Nginx nginx(data.path.string());
  if (!nginx.why_not.empty()) GTEST_SKIP() << nginx.why_not;
  ::setenv("GRIDLEAP_CHUNK_CACHE", work.file("cache").c_str(), 1);
  std::vector<uint8_t> want(64 * 64 * 64), got(want.size());
  StoreSource(store, 1 << 20).read_box(0, {0, 0, 0}, {64, 64, 64}, want.data());
  auto read_twice = [&](auto open) {
    CacheStats first, second;
    {
      auto src = open();
      src->read_box(0, {0, 0, 0}, {64, 64, 64}, got.data());
      EXPECT_EQ(got, want);
      first = src->cache_stats();
    }
    auto src = open();
    uint64_t after_open = src->cache_stats().fetch_requests;
    std::fill(got.begin(), got.end(), 0);
    src->read_box(0, {0, 0, 0}, {64, 64, 64}, got.data());
    EXPECT_EQ(got, want);
    second = src->cache_stats();
    EXPECT_GT(first.fetch_requests, after_open + 4);
    EXPECT_EQ(second.fetch_requests, after_open);  // every chunk from the disk cache

  };
  read_twice([&] { return std::make_unique<ZarrSource>(nginx.url("v.ome.zarr"), 1 << 20); });
  read_twice([&] { return std::make_unique<StoreSource>(nginx.url("vol.glstore"), 1 << 20); });
  auto d = disk_cache_json();
  ::unsetenv("GRIDLEAP_CHUNK_CACHE");
  ASSERT_FALSE(d.is_null());
  EXPECT_GT(d["hits"].get<uint64_t>(), 8u);
  EXPECT_EQ(d["bytes"].get<uint64_t>(), folder_bytes(work.file("cache")));
  EXPECT_GT(d["bytes"].get<uint64_t>(), 0u);
  // Nothing was written beside the data.
  for (auto& e : fs::directory_iterator(data.path)) {
    std::string name = e.path().filename().string();
    EXPECT_TRUE(name[0] == '.' || name == "vol.glstore" || name == "v.ome.zarr") << name;  // .out, .err: the CLI's
  }
}
