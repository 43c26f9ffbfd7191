// The asynchronous pager with a load function of the test's own: what it loads, in what order,
// how much it holds, how it fails. No GPU.
#include "render/pager.h"

#include <gtest/gtest.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

namespace gridleap {
namespace {

using namespace std::chrono_literals;

void fill(uint32_t i, LoadedBrick& b) {
  b.data.assign(8, uint8_t(i));
  b.range = {float(i), float(i) + 1};
  b.cells_q = {uint16_t(i), uint16_t(i + 1)};
}

std::vector<LoadedBrick> take_all(Pager& p, size_t want) {
  std::vector<LoadedBrick> got;
  while (got.size() < want) {
    p.wait_idle(100ms);
    for (auto& b : p.take(1000)) got.push_back(std::move(b));
  }
  return got;
}

TEST(Pager, LoadsEveryRequestedBrickOnceWithItsContents) {
  std::atomic<int> calls{0};
  Pager p([&](uint32_t i, LoadedBrick& b) { ++calls, fill(i, b); }, 3, 1000);
  p.request({5, 1, 9, 1, 5, 7});  // repeats are asked for once
  auto got = take_all(p, 4);
  EXPECT_TRUE(p.wait_idle(1s));
  std::set<uint32_t> seen;
  for (auto& b : got) {
    EXPECT_TRUE(seen.insert(b.index).second);
    EXPECT_EQ(b.data, std::vector<uint8_t>(8, uint8_t(b.index)));
    EXPECT_EQ(b.range[0], float(b.index));
    EXPECT_EQ(b.cells_q[1], b.index + 1);
  }
  EXPECT_EQ(seen, (std::set<uint32_t>{1, 5, 7, 9}));
  EXPECT_EQ(calls.load(), 4);
  EXPECT_EQ(p.stats().bricks, 4u);
  // Taken bricks may be asked for again (they may have been evicted since).
  p.request({5});
  EXPECT_EQ(take_all(p, 1)[0].index, 5u);
}

// One worker held at a gate: the order it starts bricks in, and what a new request list does to
// the bricks it has not started.
TEST(Pager, ANewRequestListReplacesTheBricksNotYetStarted) {
  std::mutex mu;
  std::condition_variable cv;
  bool open = false;
  std::vector<uint32_t> order;
  Pager p(
      [&](uint32_t i, LoadedBrick& b) {
        std::unique_lock<std::mutex> lk(mu);
        order.push_back(i);
        cv.wait(lk, [&] { return open; });
        fill(i, b);
      },
      1, 1000);
  p.request({1, 2, 3});
  while (true) {  // brick 1 is being loaded
    std::lock_guard<std::mutex> lk(mu);
    if (!order.empty()) break;
  }
  EXPECT_TRUE(p.pending(2));
  p.request({4, 1, 3});  // 2 is dropped; 1 is in flight and not asked for twice
  EXPECT_FALSE(p.pending(2));
  EXPECT_TRUE(p.pending(1));
  EXPECT_FALSE(p.wait_idle(20ms));
  {
    std::lock_guard<std::mutex> lk(mu);
    open = true;
  }
  cv.notify_all();
  auto got = take_all(p, 3);
  EXPECT_EQ(order, (std::vector<uint32_t>{1, 4, 3}));
  EXPECT_EQ(p.stats().bricks, 3u);
}

TEST(Pager, HoldsAtMostMaxReadyBricksUntilTheyAreTaken) {
  std::atomic<int> calls{0};
  Pager p([&](uint32_t i, LoadedBrick& b) { ++calls, fill(i, b); }, 2, 3);
  std::vector<uint32_t> want;
  for (uint32_t i = 0; i < 10; ++i) want.push_back(i);
  p.request(want);
  EXPECT_TRUE(p.wait_idle(2s));  // idle for a waiter: nothing can load before bricks are taken
  EXPECT_EQ(p.ready(), 3u);
  EXPECT_EQ(calls.load(), 3);
  EXPECT_FALSE(p.idle());
  auto first = p.take(2);
  ASSERT_EQ(first.size(), 2u);
  EXPECT_EQ(first[0].index, 0u);
  auto rest = take_all(p, 8);
  EXPECT_EQ(calls.load(), 10);
  EXPECT_TRUE(p.idle());
}

TEST(Pager, BricksLoadedWithoutDataTakeNoPlaceAmongTheReadyOnes) {
  // Odd bricks are found empty: their loads keep only the range. With room for 2 bricks with
  // data, the 4 empty ones queued before the second full one load beside the 2 full ones.
  std::atomic<int> calls{0};
  Pager p(
      [&](uint32_t i, LoadedBrick& b) {
        ++calls;
        fill(i, b);
        if (i % 2) b.data.clear();
      },
      1, 2);
  p.request({1, 3, 0, 5, 7, 2, 9, 4, 6});
  EXPECT_TRUE(p.wait_idle(2s));
  EXPECT_EQ(calls.load(), 6);  // 1 3 0 5 7 2; 9, 4 and 6 wait for a place
  EXPECT_EQ(p.ready(), 6u);
  auto got = p.take(100);
  size_t full = 0;
  for (const auto& b : got) full += !b.data.empty();
  EXPECT_EQ(full, 2u);
  take_all(p, 3);
  EXPECT_EQ(calls.load(), 9);
}

TEST(Pager, AFailedLoadReachesTheCallerOnceAndTheOthersStillLoad) {
  Pager p(
      [&](uint32_t i, LoadedBrick& b) {
        if (i == 3) throw std::runtime_error("brick 3: corrupt chunk c/0/0/3");
        fill(i, b);
      },
      2, 100);
  p.request({1, 3, 5});
  EXPECT_TRUE(p.wait_idle(2s));
  try {
    p.take(100);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "brick 3: corrupt chunk c/0/0/3");
  }
  EXPECT_TRUE(p.wait_idle(2s));  // the error ended the first wait: the others may still load
  auto got = p.take(100);
  EXPECT_EQ(got.size(), 2u);
  EXPECT_FALSE(p.pending(3));  // may be asked for again
  p.request({3});
  p.wait_idle(2s);
  EXPECT_THROW(p.take(100), std::runtime_error);
}

TEST(Pager, WaitIdleReturnsAtItsTimeoutWhileALoadIsSlow) {
  std::atomic<bool> release{false};
  Pager p(
      [&](uint32_t i, LoadedBrick& b) {
        while (!release) std::this_thread::sleep_for(1ms);
        fill(i, b);
      },
      1, 10);
  p.request({1});
  auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(p.wait_idle(30ms));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 30ms);
  release = true;
  EXPECT_TRUE(p.wait_idle(-1ms));
  EXPECT_EQ(p.take(10).size(), 1u);
}

TEST(Pager, StopsWithBricksQueuedAndOneLoading) {
  std::atomic<bool> started{false};
  {
    Pager p(
        [&](uint32_t i, LoadedBrick& b) {
          started = true;
          std::this_thread::sleep_for(20ms);
          fill(i, b);
        },
        1, 10);
    p.request({1, 2, 3, 4, 5, 6});
    while (!started) std::this_thread::sleep_for(1ms);
  }  // joins after the brick in flight, without loading the rest
  SUCCEED();
}

TEST(Pager, TellsEachNewListAheadOnceAndLoadsItWhateverThatDoes) {
  std::mutex mu;
  std::vector<std::vector<uint32_t>> told;
  std::atomic<bool> fail{true};
  Pager p([&](uint32_t i, LoadedBrick& b) { fill(i, b); }, 2, 3, 0, [&](const std::vector<uint32_t>& l) {
    {
      std::lock_guard<std::mutex> lk(mu);
      told.push_back(l);
    }
    if (fail) throw std::runtime_error("a hint that failed");
  });
  p.request({4, 8, 15, 16, 23});
  auto got = take_all(p, 5);
  EXPECT_EQ(got.size(), 5u);  // its error reached no one
  EXPECT_TRUE(p.wait_idle(1s));
  {
    std::lock_guard<std::mutex> lk(mu);
    ASSERT_EQ(told.size(), 1u);
    EXPECT_EQ(told[0], (std::vector<uint32_t>{4, 8, 15}));  // the first max_ready, in order
  }
  fail = false;
  p.request({42});  // one brick: nothing to fetch together
  take_all(p, 1);
  p.request({7, 9});
  take_all(p, 2);
  // Told on a loader while the other may load both: it may come after them.
  for (int k = 0; k < 200; ++k) {
    {
      std::lock_guard<std::mutex> lk(mu);
      if (told.size() >= 2) break;
    }
    std::this_thread::sleep_for(5ms);
  }
  std::lock_guard<std::mutex> lk(mu);
  ASSERT_EQ(told.size(), 2u);
  EXPECT_EQ(told[1], (std::vector<uint32_t>{7, 9}));
}

}  // namespace
}  // namespace gridleap
