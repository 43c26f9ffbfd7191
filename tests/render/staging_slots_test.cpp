// Staging slots: held from a load until its upload, in flight until the upload's fence, free
// again after; the reserve kept for uploads of bricks loaded without a slot. No GPU.
#include "render/staging_slots.h"

#include <gtest/gtest.h>

#include <set>
#include <thread>

namespace gridleap {
namespace {

TEST(StagingSlots, ASlotIsFreeAgainOnlyOnceItsUploadHasCompleted) {
  StagingSlots s(4, 0);
  std::set<size_t> got;
  for (int k = 0; k < 4; ++k) got.insert(*s.take(false));
  EXPECT_EQ(got, (std::set<size_t>{0, 1, 2, 3}));
  EXPECT_FALSE(s.take(false));
  s.uploading(2, 7);
  s.uploading(0, 8);
  EXPECT_FALSE(s.take(true));  // both still in flight
  EXPECT_EQ(s.in_flight(), 2u);
  s.completed(7);
  EXPECT_EQ(s.take(false), 2u);  // upload 8 has not completed: slot 0 stays
  EXPECT_FALSE(s.take(false));
  s.completed(9);
  EXPECT_EQ(s.take(false), 0u);
  EXPECT_EQ(s.in_flight(), 0u);
}

TEST(StagingSlots, TheLastFreedIsTakenFirst) {
  StagingSlots s(8, 0);
  EXPECT_EQ(s.take(false), 0u);  // a fresh buffer fills from its start
  EXPECT_EQ(s.take(false), 1u);
  size_t a = *s.take(false);
  s.give_back(a);
  EXPECT_EQ(s.take(false), a);  // its pages are resident
}

TEST(StagingSlots, LoadersLeaveTheReserveToUploads) {
  StagingSlots s(5, 2);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(s.take(false));
  EXPECT_FALSE(s.take(false));
  EXPECT_EQ(s.free_now(), 2u);
  EXPECT_TRUE(s.take(true));
  EXPECT_TRUE(s.take(true));
  EXPECT_FALSE(s.take(true));
}

TEST(StagingSlots, NoSlotIsHandedToTwoThreads) {
  StagingSlots s(64, 4);
  std::vector<std::vector<size_t>> held(4);
  std::vector<std::thread> ts;
  for (int t = 0; t < 4; ++t)
    ts.emplace_back([&, t] {
      for (int k = 0; k < 2000; ++k) {
        if (auto x = s.take(false)) held[t].push_back(*x);
        if (held[t].size() > 8) {
          s.give_back(held[t].front());
          held[t].erase(held[t].begin());
        }
      }
    });
  for (auto& t : ts) t.join();
  std::set<size_t> all;
  size_t n = 0;
  for (auto& h : held) all.insert(h.begin(), h.end()), n += h.size();
  EXPECT_EQ(all.size(), n);
  EXPECT_EQ(s.free_now() + n, 64u);
}

}  // namespace
}  // namespace gridleap
