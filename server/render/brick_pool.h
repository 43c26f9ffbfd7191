#pragma once
// Host bookkeeping of the GPU brick pool's slots: which brick each holds, when it was last
// used (marks the raycast writes per slot), which are pinned (the coarsest level). Eviction is
// least recently used first, never a pinned slot nor one filled during the current pass.
#include <cstdint>
#include <vector>

namespace gridleap {

class BrickPool {
 public:
  static constexpr uint32_t kNone = 0xFFFFFFFFu;
  explicit BrickPool(uint32_t slots = 0);

  uint32_t slots() const { return uint32_t(brick_.size()); }
  uint32_t used() const { return used_; }
  uint32_t brick_of(uint32_t slot) const { return brick_[slot]; }
  bool pinned(uint32_t slot) const { return pinned_[slot] != 0; }
  uint64_t last_use(uint32_t slot) const { return last_use_[slot]; }

  // Records a use mark (larger is more recent).
  void touch(uint32_t slot, uint64_t mark) {
    if (mark > last_use_[slot]) last_use_[slot] = mark;
  }
  // Starts a round of allocations: slots whose last use is below `protect_from` may be evicted,
  // oldest first; slots allocated during the round are marked `protect_from` and kept.
  void begin_round(uint64_t protect_from);
  // How many allocations the round can still make.
  uint32_t available() const;
  // A free slot, or the least recently used evictable one (its brick goes to *evicted, else
  // kNone). Returns kNone when every slot is pinned or protected.
  uint32_t allocate(uint32_t brick, uint32_t* evicted);
  void pin(uint32_t slot) { pinned_[slot] = 1; }
  // Empties a slot (e.g. its brick became empty under a new transfer function).
  void release(uint32_t slot);

 private:
  std::vector<uint32_t> brick_;
  std::vector<uint64_t> last_use_;
  std::vector<uint8_t> pinned_;
  std::vector<uint32_t> free_;
  std::vector<uint32_t> candidates_;  // evictable, most recent first (popped from the back)
  uint64_t protect_ = 0;
  uint32_t used_ = 0;
};

}  // namespace gridleap
