#pragma once
// The background classifier (design reference section 3.3): after a TF change, a thread of its
// own classifies every brick whose value range is known without reading it (a store's index),
// coarsest level first, into page-table words that a pass applies (PageTable::apply). A frame's
// first pass may wait for it a moment (wait). CPU-only (tests need no GPU).
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include "render/classify.h"
#include "render/page_table.h"

namespace gridleap {

class BrickClassifier {
 public:
  // A brick's value range (level, brick coordinates), or none where it is not known unread.
  using Range = std::function<std::optional<std::array<double, 2>>(int, const Dims3&)>;
  // Page index and word: PT_EMPTY, or PageTable::kMissingNonempty.
  using Words = std::vector<std::pair<uint32_t, uint32_t>>;

  BrickClassifier() = default;
  BrickClassifier(const BrickClassifier&) = delete;
  BrickClassifier& operator=(const BrickClassifier&) = delete;
  ~BrickClassifier() { stop(); }

  // Stops a run still going and starts one over layout's bricks under cls. range is called on
  // the classifier's thread (until stop() returns). Returns false, and starts nothing, where the
  // coarsest level's first brick has no known range (procedural sources: their bricks are
  // classified as they arrive).
  bool start(const PageLayout& layout, Range range, const Classify& cls);
  // Cancels the run (joins its thread) and drops the words it has not handed over.
  void stop();
  // Waits until the run has finished, at most wait_ms (< 0: however long it takes). Returns
  // whether it has (true when there is none).
  bool wait(int wait_ms);
  // The words classified since the last take.
  Words take();

 private:
  void run(PageLayout layout, Range range, Classify cls);

  std::thread thread_;
  std::atomic<bool> cancel_{false};
  std::mutex mu_;
  std::condition_variable cv_;
  bool running_ = false;  // under mu_: the run has not finished
  Words results_;         // under mu_
};

}  // namespace gridleap
