#pragma once
// The asynchronous pager (design reference section 3.4): loads the bricks that a pass's rays
// asked for on worker threads of its own, while the renderer's next passes raycast with what is
// resident and sample coarser levels where it is not. No GPU here: the renderer hands it a load
// function (read a brick through the host cache, in the pool's format), and applies what has
// loaded to its pool and page table between passes.
//
// Bounded: at most `max_ready` loaded bricks with data wait to be taken (the workers stop
// meanwhile; a brick the load function left without data, found empty, costs no place), and
// a new request list replaces the bricks not yet started, so a camera that moves on never leaves
// a backlog of bricks nobody needs any more.
#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <unordered_set>
#include <vector>

namespace gridleap {

// Memory outside the brick that holds its bytes: a staging slot that the upload copies from
// as it is (render/staging_slots.h). Destroyed unused, it gives the memory back.
class BrickBytes {
 public:
  virtual ~BrickBytes() = default;
  virtual uint8_t* bytes() = 0;
};

struct LoadedBrick {
  uint32_t index = 0;                  // the brick's page index
  // Its values as the pool stores them, in `staged` or else in `data`; neither: empty under the TF.
  std::unique_ptr<BrickBytes> staged;
  std::vector<uint8_t> data;
  std::array<float, 2> range{};        // raw value range
  std::vector<uint16_t> cells_q;       // quantised ranges of its cells, kCellRangeValues per cell (brick_data.h)
  bool has_data() const { return staged || !data.empty(); }
  const uint8_t* bytes() const { return staged ? staged->bytes() : data.data(); }
};

struct PagerStats {
  uint64_t bricks = 0;  // loaded so far
  double load_ms = 0;   // summed over workers: time spent in the load function
};

class Pager {
 public:
  // Fills out.data, out.range and out.cells_q for brick `index`; may throw (the error reaches
  // the renderer through take()).
  using Load = std::function<void(uint32_t index, LoadedBrick& out)>;
  // Told the first `max_ready` bricks of each new request list before they load, on one of the
  // loaders while the others load: a remote source fetches what they need together. Its
  // errors are ignored (the loads report them).
  using FetchAhead = std::function<void(const std::vector<uint32_t>& indices)>;

  // niceness: how far below the render thread the loaders run (0..19; Linux, per thread).
  Pager(Load load, int threads, size_t max_ready, int niceness = 0, FetchAhead ahead = {});
  ~Pager();
  Pager(const Pager&) = delete;
  Pager& operator=(const Pager&) = delete;

  // The bricks to load next, most wanted first. Replaces the queue of bricks not yet started;
  // bricks being loaded or waiting to be taken are not asked for twice.
  void request(const std::vector<uint32_t>& indices);
  // Drops the bricks not yet started (a new frame's requests will say what is needed).
  void clear_queue();
  // Up to `max` loaded bricks, oldest first. Rethrows a failed load (once), after which that
  // brick may be asked for again.
  std::vector<LoadedBrick> take(size_t max);
  // Waits until every requested brick has loaded (idle) or until `timeout` has passed; a
  // negative timeout waits until idle. True when idle.
  bool wait_idle(std::chrono::milliseconds timeout);
  bool idle() const;
  size_t ready() const;
  // True when `index` is queued, loading or waiting to be taken.
  bool pending(uint32_t index) const;
  // Every such brick.
  std::vector<uint32_t> pending_list() const;
  PagerStats stats() const;

 private:
  void work();

  Load load_;
  FetchAhead ahead_;
  std::vector<uint32_t> ahead_list_;  // for ahead_, not yet taken by a loader
  size_t max_ready_;
  int niceness_;
  mutable std::mutex mu_;
  std::condition_variable cv_work_;  // workers: a brick to load or room to put one
  std::condition_variable cv_done_;  // waiters: a brick loaded or failed
  std::deque<uint32_t> queue_;
  std::unordered_set<uint32_t> pending_;  // queued, loading or ready
  size_t loading_ = 0;
  std::deque<LoadedBrick> ready_;
  size_t ready_full_ = 0;  // of ready_, those with data
  std::exception_ptr error_;
  PagerStats stats_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace gridleap
