#pragma once
// A fixed pool of worker threads. parallel_for splits [0, n) over the workers and the caller.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

namespace gridleap {

class ThreadPool {
 public:
  explicit ThreadPool(int threads = 0);  // 0: hardware concurrency
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return int(workers_.size()); }
  std::future<void> submit(std::function<void()> fn);
  // Runs fn(i) for i in [0, n); rethrows the first exception after all have finished.
  void parallel_for(size_t n, const std::function<void(size_t)>& fn);

 private:
  void run();
  std::vector<std::thread> workers_;
  std::deque<std::packaged_task<void()>> tasks_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
};

}  // namespace gridleap
