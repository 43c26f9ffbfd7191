#pragma once
// One thread that runs jobs in the order they were posted: work taken off a thread that must not
// wait for it (the render thread's frame encoding), in order, so that frames reach a client in
// the order they were rendered. Bounded: post() waits while `max_queued` jobs wait to run.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace gridleap {

class SerialWorker {
 public:
  explicit SerialWorker(size_t max_queued = 8);
  ~SerialWorker();  // runs the jobs already posted, then joins
  SerialWorker(const SerialWorker&) = delete;
  SerialWorker& operator=(const SerialWorker&) = delete;

  // Jobs must not throw.
  void post(std::function<void()> job);
  // Waits until every job posted so far has run.
  void drain();

 private:
  void run();
  size_t max_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  bool busy_ = false, stop_ = false;
  std::thread thread_;
};

}  // namespace gridleap
