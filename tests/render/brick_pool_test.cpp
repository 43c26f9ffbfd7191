// The pool's slot bookkeeping against a naive model: LRU order, pins, rounds. No GPU.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>

#include "render/brick_pool.h"

namespace gridleap {
namespace {

TEST(BrickPool, EvictsLeastRecentlyUsedOutsideTheRoundAndNeverPinned) {
  BrickPool p(4);
  uint64_t ev;
  p.begin_round(1);
  uint32_t a = p.allocate(10, &ev), b = p.allocate(11, &ev), c = p.allocate(12, &ev), d = p.allocate(13, &ev);
  EXPECT_EQ(ev, BrickPool::kNoKey);
  p.pin(a);
  p.touch(b, 5);
  p.touch(c, 3);
  p.touch(d, 7);
  // Round at 6: b (5) and c (3) may go, c first; d (7) and the pinned a stay.
  p.begin_round(6);
  EXPECT_EQ(p.available(), 2u);
  EXPECT_EQ(p.allocate(20, &ev), c);
  EXPECT_EQ(ev, 12u);
  EXPECT_EQ(p.allocate(21, &ev), b);
  EXPECT_EQ(ev, 11u);
  EXPECT_EQ(p.allocate(22, &ev), BrickPool::kNone) << "what is left is pinned or newer";
  p.unpin(a);
  p.begin_round(100);
  EXPECT_EQ(p.brick_of(p.allocate(23, &ev)), 23u);
  EXPECT_EQ(ev, 10u) << "a, no longer pinned, is the oldest";
}

// Random use against a naive LRU: the same evictions.
TEST(BrickPool, MatchesANaiveLru) {
  const uint32_t n = 16;
  BrickPool p(n);
  std::map<uint64_t, uint64_t> naive;  // key -> last use
  std::map<uint64_t, uint32_t> slot;
  std::mt19937 rng(5);
  uint64_t t = 1, next_key = 0;
  for (int step = 0; step < 2000; ++step) {
    ++t;
    p.begin_round(t);
    if (!naive.empty() && rng() % 2) {
      auto it = std::next(naive.begin(), long(rng() % naive.size()));
      it->second = t;
      p.touch(slot[it->first], t);
      continue;
    }
    uint64_t key = next_key++, ev;
    uint32_t s = p.allocate(key, &ev);
    ASSERT_NE(s, BrickPool::kNone);
    if (naive.size() == n) {
      auto oldest = std::min_element(naive.begin(), naive.end(), [](auto& x, auto& y) { return x.second < y.second; });
      ASSERT_EQ(ev, oldest->first);
      naive.erase(oldest);
      slot.erase(ev);
    } else {
      ASSERT_EQ(ev, BrickPool::kNoKey);
    }
    naive[key] = t;
    slot[key] = s;
  }
}

}  // namespace
}  // namespace gridleap
