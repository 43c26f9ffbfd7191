// A session's page table over plain words and a pool of plain slots: what it maps, lets go of
// and classifies as the shared pool changes under it. Expected words are written out by hand
// from the encodings of shaders/gridleap_shared.h. No GPU.
#include "render/page_table.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace gridleap {
namespace {

constexpr uint32_t kSource = 3, kOther = 4, kNobody = 9;
constexpr uint32_t kResident = 0xC0000000u, kEmpty = 0x40000000u, kMissing = 0u, kMissingNonempty = 1u;

// The slots of a shared pool as DevicePool keeps them: a BrickPool, a generation and a range each.
// Every slot starts out holding a brick of a third dataset, seen by no table yet.
struct Slots {
  explicit Slots(uint32_t n) : lru(n), gen(n, 0), range(n, {0.f, 0.f}) {
    uint64_t evicted;
    for (uint32_t s = 0; s < n; ++s) lru.allocate(BrickPool::key(kNobody, s), &evicted);
  }
  // Another session (or this one) fills slot s with a brick: its generation changes.
  void fill(uint32_t s, uint32_t source, uint32_t brick, std::array<float, 2> r) {
    lru.release(s);  // the slot a released one goes to next
    uint64_t evicted = BrickPool::kNoKey;
    ASSERT_EQ(lru.allocate(BrickPool::key(source, brick), &evicted), s);
    gen[s] = ++next_gen;
    range[s] = r;
  }
  SlotView view() const { return {&lru, gen, range}; }
  BrickPool lru;
  std::vector<uint64_t> gen;
  std::vector<std::array<float, 2>> range;
  uint64_t next_gen = 0;
};

// Opacity only above 100 of [0, 200]: ranges below it are empty.
Classify upper_half() {
  TransferFunction tf;
  tf.colors = {{0.0, 1, 1, 1}, {1.0, 1, 1, 1}};
  tf.opacity = {{0.0, 0.0}, {0.5, 0.0}, {0.55, 1.0}, {1.0, 1.0}};
  Classify c;
  c.set(tf, {0.0, 200.0});
  return c;
}

TEST(PageTable, StartsAllMissingAndEncodesResidentWords) {
  std::vector<uint32_t> words(6, 0xDEADBEEFu);
  PageTable pt(words, 4);
  EXPECT_EQ(words, std::vector<uint32_t>(6, kMissing));
  EXPECT_EQ(PageTable::resident_word(5), kResident | 5u);
  EXPECT_EQ(PageTable::flag_of(kResident | 5u), kResident);
  EXPECT_EQ(PageTable::flag_of(kMissingNonempty), kMissing);
  EXPECT_TRUE(pt.mapped_slots().empty());
}

TEST(PageTable, SyncMapsThisSourcesSlotsWithMissingEntriesOnly) {
  std::vector<uint32_t> words(8, 0);
  PageTable pt(words, 5);
  pt.set_source(kSource);
  Slots pool(5);
  pool.fill(0, kSource, 2, {120, 150});
  pool.fill(1, kOther, 3, {120, 150});   // another dataset's brick: not this table's
  pool.fill(2, kSource, 4, {120, 150});  // its entry already classified empty: left alone
  pool.fill(3, kSource, 6, {10, 20});    // empty under the TF
  words[4] = kEmpty;
  Classify cls = upper_half();
  PageTable::Ranges ranges;
  std::vector<uint32_t> fresh = pt.sync(pool.view(), &cls, ranges);
  EXPECT_EQ(fresh, (std::vector<uint32_t>{0}));
  EXPECT_EQ(words, (std::vector<uint32_t>{0, 0, kResident | 0u, 0, kEmpty, 0, kEmpty, 0}));
  EXPECT_EQ(pt.entry_of(0), 2u);
  EXPECT_EQ(pt.entry_of(1), BrickPool::kNone);
  EXPECT_EQ(pt.entry_of(3), BrickPool::kNone);
  EXPECT_EQ(pt.mapped_slots(), (std::vector<uint32_t>{0}));
  // What it read is known for the next session: bricks 2 and 6 (4 was never mapped).
  ASSERT_EQ(ranges.size(), 2u);
  EXPECT_EQ(ranges.at(2), (std::array<float, 2>{120, 150}));
  EXPECT_EQ(ranges.at(6), (std::array<float, 2>{10, 20}));
  // Nothing changed in the pool: nothing new to map.
  EXPECT_TRUE(pt.sync(pool.view(), &cls, ranges).empty());
}

TEST(PageTable, WithoutATfNothingIsEmpty) {
  std::vector<uint32_t> words(4, 0);
  PageTable pt(words, 2);
  pt.set_source(kSource);
  Slots pool(2);
  pool.fill(0, kSource, 1, {0, 0});
  PageTable::Ranges ranges;
  EXPECT_EQ(pt.sync(pool.view(), nullptr, ranges), (std::vector<uint32_t>{0}));
  EXPECT_EQ(words[1], kResident | 0u);
}

TEST(PageTable, ASlotRefilledElsewhereLetsGoOfItsEntry) {
  std::vector<uint32_t> words(8, 0);
  PageTable pt(words, 3);
  pt.set_source(kSource);
  Slots pool(3);
  pool.fill(1, kSource, 5, {150, 160});
  Classify cls = upper_half();
  PageTable::Ranges ranges;
  ASSERT_EQ(pt.sync(pool.view(), &cls, ranges), (std::vector<uint32_t>{1}));
  ASSERT_EQ(words[5], kResident | 1u);
  // Another session evicts brick 5 for one of its own dataset: the entry is missing again, and
  // known to be worth reading (it was resident, so not empty).
  pool.fill(1, kOther, 5, {150, 160});
  EXPECT_TRUE(pt.sync(pool.view(), &cls, ranges).empty());
  EXPECT_EQ(words[5], kMissingNonempty);
  EXPECT_EQ(pt.entry_of(1), BrickPool::kNone);
  // ... and then for brick 7 of this dataset: mapped in under its new entry.
  pool.fill(1, kSource, 7, {150, 160});
  EXPECT_EQ(pt.sync(pool.view(), &cls, ranges), (std::vector<uint32_t>{1}));
  EXPECT_EQ(words[7], kResident | 1u);
  EXPECT_EQ(words[5], kMissingNonempty);
}

TEST(PageTable, FillingASlotMovesItFromItsOldEntryAndIsNotSeenAsNew) {
  std::vector<uint32_t> words(8, 0);
  PageTable pt(words, 2);
  pt.set_source(kSource);
  Slots pool(2);
  pool.fill(0, kSource, 3, {150, 160});
  Classify cls = upper_half();
  PageTable::Ranges ranges;
  ASSERT_EQ(pt.sync(pool.view(), &cls, ranges).size(), 1u);
  // This session evicts brick 3 for brick 6 and writes 6's word itself.
  pool.fill(0, kSource, 6, {150, 160});
  pt.fill(0, 6, pool.gen[0], true);
  pt.set(6, PageTable::resident_word(0));
  EXPECT_EQ(words[3], kMissingNonempty);
  EXPECT_EQ(pt.entry_of(0), 6u);
  // The next sync has nothing to do: the table saw that generation when it filled the slot.
  EXPECT_TRUE(pt.sync(pool.view(), &cls, ranges).empty());
  EXPECT_EQ(words[6], kResident | 0u);
  // A brick loaded and found empty takes a slot but maps none.
  pool.fill(1, kSource, 2, {0, 10});
  pt.fill(1, 2, pool.gen[1], false);
  EXPECT_EQ(pt.entry_of(1), BrickPool::kNone);
  EXPECT_EQ(pt.mapped_slots(), (std::vector<uint32_t>{0}));
}

TEST(PageTable, ResetUnderANewTfRemapsTheSlotsAndClassifiesKnownRanges) {
  std::vector<uint32_t> words(8, 0);
  PageTable pt(words, 3);
  pt.set_source(kSource);
  Slots pool(3);
  pool.fill(0, kSource, 1, {150, 160});
  pool.fill(1, kSource, 2, {10, 20});  // empty under the TF
  pool.fill(2, kOther, 3, {150, 160});
  PageTable::Ranges ranges = {{5, {130, 140}}, {6, {0, 50}}};
  words[7] = kResident | 2u;  // a stale word of the TF before
  Classify cls = upper_half();
  std::vector<uint32_t> mapped = pt.reset(pool.view(), cls, ranges);
  EXPECT_EQ(mapped, (std::vector<uint32_t>{0}));
  EXPECT_EQ(words, (std::vector<uint32_t>{0, kResident | 0u, kEmpty, 0, 0, kMissingNonempty, kEmpty, 0}));
  EXPECT_EQ(ranges.size(), 4u);  // bricks 1 and 2 learnt from the pool
  // The table saw every slot's generation: a sync after it maps nothing new.
  EXPECT_TRUE(pt.sync(pool.view(), &cls, ranges).empty());
}

TEST(PageTable, BackgroundWordsChangeOnlyMissingEntries) {
  std::vector<uint32_t> words = {kMissing, kMissingNonempty, kResident | 4u, kEmpty};
  PageTable pt(words, 5);
  words = {kMissing, kMissingNonempty, kResident | 4u, kEmpty};  // the constructor cleared them
  pt.apply({{0, kEmpty}, {1, kEmpty}, {2, kEmpty}, {3, kMissingNonempty}});
  EXPECT_EQ(words, (std::vector<uint32_t>{kEmpty, kEmpty, kResident | 4u, kEmpty}));
}

}  // namespace
}  // namespace gridleap
