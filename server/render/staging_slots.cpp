#include "render/staging_slots.h"

#include <algorithm>

#include "core/error.h"

namespace gridleap {

StagingSlots::StagingSlots(size_t slots, size_t reserve) : slots_(slots), reserve_(std::min(reserve, slots)) {
  GL_CHECK(slots > 0);
  // Slot 0 on top: a fresh buffer fills from its start.
  for (size_t s = slots; s-- > 0;) free_.push_back(s);
}

void StagingSlots::reclaim_locked() {
  while (!flight_.empty() && flight_.front().first <= done_) {
    free_.push_back(flight_.front().second);
    flight_.pop_front();
  }
}

std::optional<size_t> StagingSlots::take(bool from_reserve) {
  std::lock_guard<std::mutex> lk(mu_);
  reclaim_locked();
  if (free_.empty() || (!from_reserve && free_.size() <= reserve_)) return std::nullopt;
  size_t s = free_.back();
  free_.pop_back();
  return s;
}

void StagingSlots::give_back(size_t slot) {
  GL_CHECK(slot < slots_);
  std::lock_guard<std::mutex> lk(mu_);
  free_.push_back(slot);
}

void StagingSlots::uploading(size_t slot, uint64_t upload) {
  GL_CHECK(slot < slots_);
  std::lock_guard<std::mutex> lk(mu_);
  GL_CHECK(flight_.empty() || flight_.back().first <= upload);
  flight_.push_back({upload, slot});
}

void StagingSlots::completed(uint64_t upload) {
  std::lock_guard<std::mutex> lk(mu_);
  done_ = std::max(done_, upload);
  reclaim_locked();
}

size_t StagingSlots::free_now() const {
  std::lock_guard<std::mutex> lk(mu_);
  size_t n = free_.size();
  for (const auto& f : flight_)
    if (f.first <= done_) ++n;
  return n;
}

size_t StagingSlots::in_flight() const {
  std::lock_guard<std::mutex> lk(mu_);
  size_t n = 0;
  for (const auto& f : flight_)
    if (f.first > done_) ++n;
  return n;
}

}  // namespace gridleap
