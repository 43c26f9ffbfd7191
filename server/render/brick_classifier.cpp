#include "render/brick_classifier.h"

#include <chrono>

#include "gridleap_shared.h"

namespace gridleap {

namespace {
// Words are handed over a row of bricks at a time, once this many have gathered: a pass takes
// them in batches without the thread holding the lock per brick.
constexpr size_t kBatch = 4096;
}  // namespace

bool BrickClassifier::start(const PageLayout& layout, Range range, const Classify& cls) {
  stop();
  if (layout.levels() == 0 || !range(layout.levels() - 1, {0, 0, 0})) return false;
  {
    std::lock_guard<std::mutex> lk(mu_);
    running_ = true;
  }
  thread_ = std::thread([this, layout, range = std::move(range), cls]() mutable {
    run(std::move(layout), std::move(range), std::move(cls));
  });
  return true;
}

void BrickClassifier::run(PageLayout layout, Range range, Classify cls) {
  Words chunk;
  for (int L = layout.levels() - 1; L >= 0 && !cancel_; --L) {
    const LevelLayout& l = layout.level(L);
    for (int64_t z = 0; z < l.grid[2] && !cancel_; ++z)
      for (int64_t y = 0; y < l.grid[1] && !cancel_; ++y) {
        for (int64_t x = 0; x < l.grid[0]; ++x) {
          auto r = range(L, {x, y, z});
          if (!r) continue;
          uint32_t w = cls.empty((*r)[0], (*r)[1]) ? gpu::PT_EMPTY : PageTable::kMissingNonempty;
          chunk.push_back({layout.index(L, {x, y, z}), w});
        }
        if (chunk.size() >= kBatch) {
          std::lock_guard<std::mutex> lk(mu_);
          results_.insert(results_.end(), chunk.begin(), chunk.end());
          chunk.clear();
        }
      }
  }
  std::lock_guard<std::mutex> lk(mu_);
  results_.insert(results_.end(), chunk.begin(), chunk.end());
  running_ = false;
  cv_.notify_all();
}

void BrickClassifier::stop() {
  if (thread_.joinable()) {
    cancel_ = true;
    thread_.join();
  }
  cancel_ = false;
  std::lock_guard<std::mutex> lk(mu_);
  running_ = false;
  results_.clear();
}

bool BrickClassifier::wait(int wait_ms) {
  std::unique_lock<std::mutex> lk(mu_);
  if (wait_ms < 0) {
    cv_.wait(lk, [&] { return !running_; });
    return true;
  }
  return cv_.wait_for(lk, std::chrono::milliseconds(wait_ms), [&] { return !running_; });
}

BrickClassifier::Words BrickClassifier::take() {
  Words out;
  std::lock_guard<std::mutex> lk(mu_);
  out.swap(results_);
  return out;
}

}  // namespace gridleap
