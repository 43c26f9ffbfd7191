#include "store/host_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

using namespace gridleap;

namespace {
HostCache::Value blob(size_t n, uint8_t fill) {
  return std::make_shared<const std::vector<uint8_t>>(n, fill);
}
}  // namespace

TEST(HostCache, RespectsByteBoundAndEvictsLeastRecentlyUsed) {
  HostCache c(1000);
  int loads = 0;
  auto get = [&](uint64_t k) {
    return c.get(k, [&] {
      ++loads;
      return blob(300, uint8_t(k));
    });
  };
  get(1);
  get(2);
  get(3);  // 900 bytes
  EXPECT_EQ(c.stats().bytes, 900u);
  EXPECT_EQ(c.stats().evictions, 0u);
  get(1);  // hit: 1 becomes most recent, 2 is now the oldest
  get(4);  // 1200 > 1000: evicts 2
  CacheStats s = c.stats();
  EXPECT_EQ(s.hits, 1u);
  EXPECT_EQ(s.misses, 4u);
  EXPECT_EQ(s.evictions, 1u);
  EXPECT_EQ(s.entries, 3u);
  EXPECT_EQ(s.bytes, 900u);
  EXPECT_EQ(s.capacity, 1000u);
  EXPECT_FALSE(c.contains(2));
  EXPECT_TRUE(c.contains(1));
  EXPECT_TRUE(c.contains(3));
  EXPECT_TRUE(c.contains(4));
  EXPECT_EQ((*get(3))[0], 3);
  EXPECT_EQ(loads, 4);
  for (uint64_t k = 10; k < 100; ++k) {
    get(k);
    ASSERT_LE(c.stats().bytes, 1000u);
  }
  // An entry larger than the whole cache is served but not kept.
  auto big = c.get(500, [] { return blob(5000, 7); });
  EXPECT_EQ(big->size(), 5000u);
  EXPECT_FALSE(c.contains(500));
  EXPECT_LE(c.stats().bytes, 1000u);
}

TEST(HostCache, ConcurrentMissesOnOneKeyLoadOnce) {
  HostCache c(1 << 20);
  std::atomic<int> loads{0};
  std::vector<std::thread> ts;
  std::vector<HostCache::Value> got(8);
  for (int i = 0; i < 8; ++i)
    ts.emplace_back([&, i] {
      got[i] = c.get(42, [&] {
        ++loads;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        return blob(100, 42);
      });
    });
  for (auto& t : ts) t.join();
  EXPECT_EQ(loads.load(), 1);
  for (auto& g : got) EXPECT_EQ(g.get(), got[0].get());
  EXPECT_EQ(c.stats().misses, 1u);
  EXPECT_EQ(c.stats().hits, 7u);
}

TEST(HostCache, LoaderErrorsReachEveryWaiterAndAreNotCached) {
  HostCache c(1 << 20);
  std::atomic<int> loads{0};
  auto failing = [&]() -> HostCache::Value {
    ++loads;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    throw std::runtime_error("bad brick");
  };
  std::atomic<int> errors{0};
  std::vector<std::thread> ts;
  for (int i = 0; i < 4; ++i)
    ts.emplace_back([&] {
      try {
        c.get(7, failing);
      } catch (const std::runtime_error&) {
        ++errors;
      }
    });
  for (auto& t : ts) t.join();
  EXPECT_EQ(errors.load(), 4);
  EXPECT_FALSE(c.contains(7));
  auto v = c.get(7, [] { return blob(10, 1); });  // a later try loads again
  EXPECT_EQ(v->size(), 10u);
}

TEST(HostCache, ManyThreadsStayWithinBound) {
  HostCache c(10000);
  std::vector<std::thread> ts;
  for (int t = 0; t < 4; ++t)
    ts.emplace_back([&, t] {
      for (int i = 0; i < 2000; ++i) {
        uint64_t k = uint64_t((i * 7 + t * 13) % 97);
        auto v = c.get(k, [&] { return blob(512, uint8_t(k)); });
        ASSERT_EQ((*v)[0], uint8_t(k));
      }
    });
  for (auto& t : ts) t.join();
  CacheStats s = c.stats();
  EXPECT_LE(s.bytes, 10000u);
  EXPECT_EQ(s.hits + s.misses, 8000u);
  EXPECT_EQ(s.bytes, s.entries * 512);
  EXPECT_GT(s.evictions, 0u);
}

TEST(HostCache, LoadManyLoadsOnlyWhatIsMissingAndConcurrentGetsWait) {
  HostCache c(1 << 20);
  c.get(2, [] { return blob(10, 2); });
  std::atomic<bool> in_load{false}, release{false};
  std::vector<uint64_t> asked;
  std::thread batch([&] {
    c.load_many({1, 2, 3}, [&](const std::vector<uint64_t>& keys) {
      asked = keys;
      in_load = true;
      while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      std::vector<HostCache::Value> v;
      for (uint64_t k : keys) v.push_back(blob(10, uint8_t(k)));
      return v;
    });
  });
  while (!in_load) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  // Key 3 is being loaded by the batch: this get must wait for it, not load it again.
  int own_loads = 0;
  std::thread getter([&] {
    auto v = c.get(3, [&] {
      ++own_loads;
      return blob(10, 99);
    });
    EXPECT_EQ((*v)[0], 3);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  release = true;
  batch.join();
  getter.join();
  EXPECT_EQ(asked, (std::vector<uint64_t>{1, 3}));
  EXPECT_EQ(own_loads, 0);
  EXPECT_TRUE(c.contains(1));
  EXPECT_TRUE(c.contains(3));
  EXPECT_EQ(c.stats().misses, 3u);  // 2 on its own, then 1 and 3 in the batch
}

TEST(HostCache, LoadManyErrorsReachWaitersAndCacheNothing) {
  HostCache c(1 << 20);
  EXPECT_THROW(c.load_many({5, 6}, [](const std::vector<uint64_t>&) -> std::vector<HostCache::Value> {
    throw std::runtime_error("fetch failed");
  }),
               std::runtime_error);
  EXPECT_FALSE(c.contains(5));
  EXPECT_EQ((*c.get(5, [] { return blob(4, 5); }))[0], 5);
}
