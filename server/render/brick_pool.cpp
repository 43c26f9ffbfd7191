#include "render/brick_pool.h"

#include <algorithm>

#include "core/error.h"

namespace gridleap {

BrickPool::BrickPool(uint32_t slots)
    : brick_(slots, kNoKey), last_use_(slots, 0), pins_(slots, 0) {
  free_.reserve(slots);
  for (uint32_t s = slots; s-- > 0;) free_.push_back(s);  // slot 0 first
}

void BrickPool::begin_round(uint64_t protect_from) {
  protect_ = protect_from;
  candidates_.clear();
  for (uint32_t s = 0; s < slots(); ++s)
    if (brick_[s] != kNoKey && !pins_[s] && last_use_[s] < protect_from) candidates_.push_back(s);
  std::sort(candidates_.begin(), candidates_.end(), [&](uint32_t a, uint32_t b) {
    return last_use_[a] != last_use_[b] ? last_use_[a] > last_use_[b] : a > b;
  });
}

uint32_t BrickPool::available() const { return uint32_t(free_.size() + candidates_.size()); }

uint32_t BrickPool::allocate(uint64_t brick, uint64_t* evicted) {
  *evicted = kNoKey;
  uint32_t s = kNone;
  if (!free_.empty()) {
    s = free_.back();
    free_.pop_back();
    ++used_;
  } else {
    // Candidates may have been released or re-protected since the round began.
    while (!candidates_.empty()) {
      uint32_t c = candidates_.back();
      candidates_.pop_back();
      if (brick_[c] != kNoKey && !pins_[c] && last_use_[c] < protect_) {
        s = c;
        *evicted = brick_[c];
        break;
      }
    }
    if (s == kNone) return kNone;
  }
  brick_[s] = brick;
  last_use_[s] = protect_;
  return s;
}

void BrickPool::release(uint32_t slot) {
  GL_CHECK(slot < slots());
  if (brick_[slot] == kNoKey) return;
  brick_[slot] = kNoKey;
  pins_[slot] = 0;
  last_use_[slot] = 0;
  free_.push_back(slot);
  --used_;
}

}  // namespace gridleap
