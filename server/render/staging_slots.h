#pragma once
// Which slots of a staging buffer are free (design reference section 3.4's uploads): the pager's
// threads write loaded bricks straight into staging slots, and an upload copies them to the pool
// without another copy. A slot is held from its load until its upload, then in flight until the
// device has finished that upload (its fence), and only then free again: released by fence,
// never by waiting on each submission. CPU-only and thread-safe (loaders take, render threads
// upload and give back).
//
// `reserve` slots are kept for whoever uploads a brick that was loaded without one (the loaders
// found none free): take(true) may use them, take(false) may not, so an upload always finds a
// slot once the uploads in flight have finished.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

namespace gridleap {

class StagingSlots {
 public:
  StagingSlots(size_t slots, size_t reserve);
  StagingSlots(const StagingSlots&) = delete;
  StagingSlots& operator=(const StagingSlots&) = delete;

  // A free slot, the most recently freed first (its pages are resident), or none. Slots whose
  // upload has completed (completed()) are free.
  std::optional<size_t> take(bool from_reserve);
  // A slot taken but never uploaded: free at once.
  void give_back(size_t slot);
  // A slot copied by upload number `upload`: free once that upload has completed.
  void uploading(size_t slot, uint64_t upload);
  // Every upload up to number `upload` has completed.
  void completed(uint64_t upload);

  size_t slots() const { return slots_; }
  size_t free_now() const;
  size_t in_flight() const;

 private:
  void reclaim_locked();
  size_t slots_, reserve_;
  mutable std::mutex mu_;
  std::vector<size_t> free_;                     // a stack: the last freed on top
  std::deque<std::pair<uint64_t, size_t>> flight_;  // (upload, slot), uploads in order
  uint64_t done_ = 0;                            // uploads completed up to this number
};

}  // namespace gridleap
