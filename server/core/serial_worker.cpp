#include "core/serial_worker.h"

#include <algorithm>

namespace gridleap {

SerialWorker::SerialWorker(size_t max_queued) : max_(std::max<size_t>(1, max_queued)), thread_([this] { run(); }) {}

SerialWorker::~SerialWorker() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void SerialWorker::post(std::function<void()> job) {
  std::unique_lock<std::mutex> lk(mu_);
  cv_.wait(lk, [&] { return jobs_.size() < max_; });
  jobs_.push_back(std::move(job));
  cv_.notify_all();
}

void SerialWorker::drain() {
  std::unique_lock<std::mutex> lk(mu_);
  cv_.wait(lk, [&] { return jobs_.empty() && !busy_; });
}

void SerialWorker::run() {
  std::unique_lock<std::mutex> lk(mu_);
  for (;;) {
    cv_.wait(lk, [&] { return stop_ || !jobs_.empty(); });
    if (jobs_.empty()) return;  // stopping, and nothing left to run
    std::function<void()> job = std::move(jobs_.front());
    jobs_.pop_front();
    busy_ = true;
    cv_.notify_all();
    lk.unlock();
    job();
    lk.lock();
    busy_ = false;
    cv_.notify_all();
  }
}

}  // namespace gridleap
