#pragma once
// Host bookkeeping of the GPU brick pool's slots: which brick each holds (a 64-bit key: the pool
// is shared by sources), when it was last used (marks the raycast writes per slot), how many
// renderers pin it (their coarsest level). Eviction is least recently used first, never a
// pinned slot nor one filled during the current round. CPU-only (tests need no GPU).
#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace gridleap {

class BrickPool {
 public:
  static constexpr uint32_t kNone = 0xFFFFFFFFu;     // no slot
  static constexpr uint64_t kNoKey = ~uint64_t(0);  // no brick
  explicit BrickPool(uint32_t slots = 0);

  // Sources share the pool and are told apart by a small id: a slot holds key(source, brick).
  static uint64_t key(uint32_t source, uint32_t brick) { return (uint64_t(source) << 32) | brick; }
  static uint32_t source_of(uint64_t key) { return uint32_t(key >> 32); }
  static uint32_t brick_of_key(uint64_t key) { return uint32_t(key); }

  uint32_t slots() const { return uint32_t(brick_.size()); }
  uint32_t used() const { return used_; }
  uint64_t brick_of(uint32_t slot) const { return brick_[slot]; }
  bool pinned(uint32_t slot) const { return pins_[slot] != 0; }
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
  // kNoKey). Returns kNone when every slot is pinned or protected.
  uint32_t allocate(uint64_t brick, uint64_t* evicted);
  void pin(uint32_t slot) { ++pins_[slot]; }
  void unpin(uint32_t slot) {
    if (pins_[slot] > 0) --pins_[slot];
  }
  // Empties a slot.
  void release(uint32_t slot);

 private:
  std::vector<uint64_t> brick_;
  std::vector<uint64_t> last_use_;
  std::vector<uint32_t> pins_;
  std::vector<uint32_t> free_;
  std::vector<uint32_t> candidates_;  // evictable, most recent first (popped from the back)
  uint64_t protect_ = 0;
  uint32_t used_ = 0;
};

// What a session's page table reads of the pool's slots (DevicePool::slot_view, or a test's):
// per slot the key it holds, its generation (changed whenever its contents are) and its
// brick's value range.
struct SlotView {
  const BrickPool* lru = nullptr;
  std::span<const uint64_t> generation;
  std::span<const std::array<float, 2>> range;
};

}  // namespace gridleap
