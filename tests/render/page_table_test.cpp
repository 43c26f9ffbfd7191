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

// A table of this source's `entries` bricks over a pool of `slots`, under upper_half().
struct Table {
  Table(size_t entries, uint32_t slots) : words(entries, 0), pt(words, slots), pool(slots), cls(upper_half()) {
    pt.set_source(kSource);
  }
  std::vector<uint32_t> sync() { return pt.sync(pool.view(), &cls, ranges); }
  std::vector<uint32_t> words;
  PageTable pt;
  Slots pool;
  Classify cls;
  PageTable::Ranges ranges;
};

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
  Table t(8, 5);
  t.pool.fill(0, kSource, 2, {120, 150});
  t.pool.fill(1, kOther, 3, {120, 150});   // another dataset's brick: not this table's
  t.pool.fill(2, kSource, 4, {120, 150});  // its entry already classified empty: left alone
  t.pool.fill(3, kSource, 6, {10, 20});    // empty under the TF
  t.words[4] = kEmpty;
  EXPECT_EQ(t.sync(), (std::vector<uint32_t>{0}));
  EXPECT_EQ(t.words, (std::vector<uint32_t>{0, 0, kResident | 0u, 0, kEmpty, 0, kEmpty, 0}));
  EXPECT_EQ(t.pt.entry_of(0), 2u);
  EXPECT_EQ(t.pt.entry_of(1), BrickPool::kNone);
  EXPECT_EQ(t.pt.entry_of(3), BrickPool::kNone);
  EXPECT_EQ(t.pt.mapped_slots(), (std::vector<uint32_t>{0}));
  // What it read is known for the next session: bricks 2 and 6 (4 was never mapped).
  ASSERT_EQ(t.ranges.size(), 2u);
  EXPECT_EQ(t.ranges.at(2), (std::array<float, 2>{120, 150}));
  EXPECT_EQ(t.ranges.at(6), (std::array<float, 2>{10, 20}));
  // Nothing changed in the pool: nothing new to map.
  EXPECT_TRUE(t.sync().empty());
}

TEST(PageTable, WithoutATfNothingIsEmpty) {
  Table t(4, 2);
  t.pool.fill(0, kSource, 1, {0, 0});
  EXPECT_EQ(t.pt.sync(t.pool.view(), nullptr, t.ranges), (std::vector<uint32_t>{0}));
  EXPECT_EQ(t.words[1], kResident | 0u);
}

TEST(PageTable, ASlotRefilledElsewhereLetsGoOfItsEntry) {
  Table t(8, 3);
  t.pool.fill(1, kSource, 5, {150, 160});
  ASSERT_EQ(t.sync(), (std::vector<uint32_t>{1}));
  ASSERT_EQ(t.words[5], kResident | 1u);
  // Another session evicts brick 5 for one of its own dataset: the entry is missing again, and
  // known to be worth reading (it was resident, so not empty).
  t.pool.fill(1, kOther, 5, {150, 160});
  EXPECT_TRUE(t.sync().empty());
  EXPECT_EQ(t.words[5], kMissingNonempty);
  EXPECT_EQ(t.pt.entry_of(1), BrickPool::kNone);
  // ... and then for brick 7 of this dataset: mapped in under its new entry.
  t.pool.fill(1, kSource, 7, {150, 160});
  EXPECT_EQ(t.sync(), (std::vector<uint32_t>{1}));
  EXPECT_EQ(t.words[7], kResident | 1u);
  EXPECT_EQ(t.words[5], kMissingNonempty);
}

TEST(PageTable, FillingASlotMovesItFromItsOldEntryAndIsNotSeenAsNew) {
  Table t(8, 2);
  t.pool.fill(0, kSource, 3, {150, 160});
  ASSERT_EQ(t.sync().size(), 1u);
  // This session evicts brick 3 for brick 6 and writes 6's word itself.
  t.pool.fill(0, kSource, 6, {150, 160});
  t.pt.fill(0, 6, t.pool.gen[0], true);
  t.pt.set(6, PageTable::resident_word(0));
  EXPECT_EQ(t.words[3], kMissingNonempty);
  EXPECT_EQ(t.pt.entry_of(0), 6u);
  // The next sync has nothing to do: the table saw that generation when it filled the slot.
  EXPECT_TRUE(t.sync().empty());
  EXPECT_EQ(t.words[6], kResident | 0u);
  // A brick loaded and found empty takes a slot but maps none.
  t.pool.fill(1, kSource, 2, {0, 10});
  t.pt.fill(1, 2, t.pool.gen[1], false);
  EXPECT_EQ(t.pt.entry_of(1), BrickPool::kNone);
  EXPECT_EQ(t.pt.mapped_slots(), (std::vector<uint32_t>{0}));
}

TEST(PageTable, ResetUnderANewTfRemapsTheSlotsAndClassifiesKnownRanges) {
  Table t(8, 3);
  t.pool.fill(0, kSource, 1, {150, 160});
  t.pool.fill(1, kSource, 2, {10, 20});  // empty under the TF
  t.pool.fill(2, kOther, 3, {150, 160});
  t.ranges = {{5, {130, 140}}, {6, {0, 50}}};
  t.words[7] = kResident | 2u;  // a stale word of the TF before
  EXPECT_EQ(t.pt.reset(t.pool.view(), t.cls, t.ranges), (std::vector<uint32_t>{0}));
  EXPECT_EQ(t.words, (std::vector<uint32_t>{0, kResident | 0u, kEmpty, 0, 0, kMissingNonempty, kEmpty, 0}));
  EXPECT_EQ(t.ranges.size(), 4u);  // bricks 1 and 2 learnt from the pool
  // The table saw every slot's generation: a sync after it maps nothing new.
  EXPECT_TRUE(t.sync().empty());
}

TEST(PageTable, BackgroundWordsChangeOnlyMissingEntries) {
  Table t(4, 5);
  t.words = {kMissing, kMissingNonempty, kResident | 4u, kEmpty};  // same size: the span holds
  t.pt.apply({{0, kEmpty}, {1, kEmpty}, {2, kEmpty}, {3, kMissingNonempty}});
  EXPECT_EQ(t.words, (std::vector<uint32_t>{kEmpty, kEmpty, kResident | 4u, kEmpty}));
}

}  // namespace
}  // namespace gridleap
