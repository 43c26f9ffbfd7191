#pragma once
// The page table (the paper's section 3.3 metadata): one 32-bit word per render brick of every
// level, level 0 first. PageLayout says where each brick's word sits; PageTable is a session's
// words and which of them map which slot of the shared pool. Word encodings are in
// shaders/gridleap_shared.h; hash-table keys are 1 + the page index. CPU-only (tests need no GPU).
#include <array>
#include <cstdint>
#include <span>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/levels.h"
#include "gridleap_shared.h"
#include "render/brick_pool.h"
#include "render/classify.h"

namespace gridleap {

struct LevelLayout {
  Dims3 dims{};   // voxels
  Dims3 grid{};   // bricks
  uint64_t offset = 0;
};

class PageLayout {
 public:
  PageLayout() = default;
  // Throws Error when the table would not fit 32-bit keys.
  PageLayout(const std::vector<LevelDesc>& levels, int brick);
  int levels() const { return int(levels_.size()); }
  int brick() const { return brick_; }
  const LevelLayout& level(int L) const { return levels_[L]; }
  uint64_t total() const { return total_; }
  uint32_t index(int L, const Dims3& b) const {
    const LevelLayout& l = levels_[L];
    return uint32_t(l.offset + uint64_t(b[0] + l.grid[0] * (b[1] + l.grid[1] * b[2])));
  }
  // Inverse of index(); returns false for an index past the table.
  bool decode(uint32_t index, int* L, Dims3* b) const;

 private:
  std::vector<LevelLayout> levels_;
  int brick_ = 0;
  uint64_t total_ = 0;
};

// A session's page table over words it does not own (the renderer's host-visible buffer, which
// the raycast reads; a test's vector). The pool is shared: other sessions refill slots, and a
// slot's generation changing tells this table to let go of the entry that mapped it. The words
// of bricks found empty depend on this session's TF; so do which slots it maps at all.
class PageTable {
 public:
  // The value ranges of a source's bricks read so far (DevicePool::learned, shared).
  using Ranges = std::unordered_map<uint32_t, std::array<float, 2>>;
  static uint32_t resident_word(uint32_t slot) { return gpu::PT_RESIDENT | slot; }
  static uint32_t flag_of(uint32_t w) { return w & gpu::PT_FLAG_MASK; }
  // A brick known to be worth reading: missing, and not empty under the TF.
  static constexpr uint32_t kMissingNonempty = gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY;

  PageTable() = default;
  // words: one per brick (PageLayout::total()), all made missing; slots: the pool's.
  PageTable(std::span<uint32_t> words, uint32_t slots);

  uint32_t* words() const { return words_.data(); }
  size_t size() const { return words_.size(); }
  uint32_t operator[](uint32_t i) const { return words_[i]; }
  void set(uint32_t i, uint32_t w) { words_[i] = w; }
  bool missing(uint32_t i) const { return flag_of(words_[i]) == gpu::PT_MISSING; }
  // The entry that maps slot s, or BrickPool::kNone.
  uint32_t entry_of(uint32_t s) const { return mine_[s]; }
  // The slots some entry maps: those a pass of this session may sample.
  std::vector<uint32_t> mapped_slots() const;
  // This session's source in the pool's keys (BrickPool::key).
  void set_source(uint32_t id) { source_ = id; }

  // Points entry i at slot s, which holds a brick of value range r (recorded in ranges), or
  // marks it empty when cls (the TF's; null before there is one) says so. Returns whether s
  // now maps i.
  bool map(uint32_t s, uint32_t i, std::array<float, 2> r, const Classify* cls, Ranges& ranges);
  // Catches up with the pool: slots refilled since the last look drop out, slots that now hold
  // a brick of this source whose entry is missing map in. Returns the slots newly mapped.
  std::vector<uint32_t> sync(const SlotView& pool, const Classify* cls, Ranges& ranges);
  // This session filled slot s (now of generation gen) with brick i: the entry that mapped s
  // lets go of it; s maps i when `maps` (i's word is the caller's to write, once uploaded).
  void fill(uint32_t s, uint32_t i, uint64_t gen, bool maps);
  // Under a new TF: every entry missing, then the pool's slots of this source mapped again and
  // the bricks of known range classified. Returns the slots mapped.
  std::vector<uint32_t> reset(const SlotView& pool, const Classify& cls, Ranges& ranges);
  // Words of a background classification (page index, word): only missing entries take theirs,
  // a brick loaded meanwhile keeps its slot.
  void apply(const std::vector<std::pair<uint32_t, uint32_t>>& words);

 private:
  void unmap(uint32_t s);

  std::span<uint32_t> words_;
  std::vector<uint32_t> mine_;  // per slot: the entry that maps it, or BrickPool::kNone
  std::vector<uint64_t> seen_;  // per slot: its generation when this table last looked
  uint32_t source_ = 0;
};

}  // namespace gridleap
