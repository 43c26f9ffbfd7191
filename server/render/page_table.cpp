#include "render/page_table.h"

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

}  // namespace gridleap
