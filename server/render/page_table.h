#pragma once
// Where each brick of each level sits in the page table: one 32-bit word per render brick of
// every level, level 0 first (the paper's section 3.3 metadata). Word encodings are in
// shaders/gridleap_shared.h; hash-table keys are 1 + the page index.
#include <cstdint>
#include <vector>

#include "core/levels.h"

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

}  // namespace gridleap
