#include "render/page_table.h"

#include <algorithm>
#include <string>

#include "core/error.h"

namespace gridleap {

PageLayout::PageLayout(const std::vector<LevelDesc>& levels, int brick) : brick_(brick) {
  if (levels.empty()) throw Error("page table: the source has no levels");
  uint64_t off = 0;
  for (const LevelDesc& d : levels) {
    LevelLayout l;
    l.dims = d.dims;
    l.grid = brick_grid(d.dims, brick);
    l.offset = off;
    off += uint64_t(l.grid[0]) * uint64_t(l.grid[1]) * uint64_t(l.grid[2]);
    levels_.push_back(l);
  }
  total_ = off;
  // Keys are 1 + index in 32 bits and slots leave the top two bits for flags.
  if (total_ >= (1ull << 32) - 1)
    throw Error("page table: " + std::to_string(total_) + " bricks of edge " + std::to_string(brick) +
                " exceed 32-bit brick keys; use a larger --brick");
}

bool PageLayout::decode(uint32_t index, int* L, Dims3* b) const {
  for (int i = int(levels_.size()) - 1; i >= 0; --i) {
    if (index >= levels_[i].offset) {
      uint64_t r = index - levels_[i].offset;
      const Dims3& g = levels_[i].grid;
      if (r >= uint64_t(g[0] * g[1] * g[2])) return false;
      *L = i;
      (*b)[0] = int64_t(r % uint64_t(g[0]));
      (*b)[1] = int64_t((r / uint64_t(g[0])) % uint64_t(g[1]));
      (*b)[2] = int64_t(r / uint64_t(g[0] * g[1]));
      return true;
    }
  }
  return false;
}

PageTable::PageTable(std::span<uint32_t> words, uint32_t slots)
    : words_(words), mine_(slots, BrickPool::kNone), seen_(slots, 0) {
  std::fill(words_.begin(), words_.end(), gpu::PT_MISSING);
}

std::vector<uint32_t> PageTable::mapped_slots() const {
  std::vector<uint32_t> out;
  for (uint32_t s = 0; s < uint32_t(mine_.size()); ++s)
    if (mine_[s] != BrickPool::kNone) out.push_back(s);
  return out;
}

bool PageTable::map(uint32_t s, uint32_t i, std::array<float, 2> r, const Classify* cls, Ranges& ranges) {
  ranges[i] = r;
  if (cls && cls->empty(r[0], r[1])) {
    words_[i] = gpu::PT_EMPTY;
  } else {
    words_[i] = resident_word(s);
    mine_[s] = i;
  }
  return mine_[s] == i;
}

void PageTable::unmap(uint32_t s) {
  if (mine_[s] == BrickPool::kNone) return;
  words_[mine_[s]] = kMissingNonempty;
  mine_[s] = BrickPool::kNone;
}

std::vector<uint32_t> PageTable::sync(const SlotView& pool, const Classify* cls, Ranges& ranges) {
  std::vector<uint32_t> fresh;
  for (uint32_t s = 0; s < uint32_t(mine_.size()); ++s) {
    uint64_t g = pool.generation[s];
    if (g == seen_[s]) continue;
    seen_[s] = g;
    unmap(s);
    uint64_t k = pool.lru->brick_of(s);
    if (k == BrickPool::kNoKey || BrickPool::source_of(k) != source_) continue;
    uint32_t i = BrickPool::brick_of_key(k);
    if (!missing(i)) continue;
    if (map(s, i, pool.range[s], cls, ranges)) fresh.push_back(s);
  }
  return fresh;
}

void PageTable::fill(uint32_t s, uint32_t i, uint64_t gen, bool maps) {
  unmap(s);
  seen_[s] = gen;
  if (maps) mine_[s] = i;
}

std::vector<uint32_t> PageTable::reset(const SlotView& pool, const Classify& cls, Ranges& ranges) {
  std::fill(words_.begin(), words_.end(), gpu::PT_MISSING);
  std::fill(mine_.begin(), mine_.end(), BrickPool::kNone);
  for (uint32_t s = 0; s < uint32_t(mine_.size()); ++s) {
    seen_[s] = pool.generation[s];
    uint64_t k = pool.lru->brick_of(s);
    if (k != BrickPool::kNoKey && BrickPool::source_of(k) == source_)
      map(s, BrickPool::brick_of_key(k), pool.range[s], &cls, ranges);
  }
  for (const auto& [i, rg] : ranges)
    if (missing(i)) words_[i] = cls.empty(rg[0], rg[1]) ? gpu::PT_EMPTY : kMissingNonempty;
  return mapped_slots();
}

void PageTable::apply(const std::vector<std::pair<uint32_t, uint32_t>>& words) {
  for (auto [i, w] : words)
    if (missing(i)) words_[i] = w;
}

}  // namespace gridleap
