#include "render/pager.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "core/error.h"

namespace gridleap {

using Clock = std::chrono::steady_clock;

Pager::Pager(Load load, int threads, size_t max_ready, int niceness, FetchAhead ahead)
    : load_(std::move(load)),
      ahead_(std::move(ahead)),
      max_ready_(std::max<size_t>(1, max_ready)),
      niceness_(std::clamp(niceness, 0, 19)) {
  GL_CHECK(load_);
  int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  for (int i = 0; i < n; ++i) threads_.emplace_back([this] { work(); });
}

Pager::~Pager() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
    queue_.clear();
  }
  cv_work_.notify_all();
  for (auto& t : threads_) t.join();
}

void Pager::request(const std::vector<uint32_t>& indices) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (uint32_t i : queue_) pending_.erase(i);
    queue_.clear();
    for (uint32_t i : indices)
      if (pending_.insert(i).second) queue_.push_back(i);
    if (ahead_ && queue_.size() > 1)
      ahead_list_.assign(queue_.begin(), queue_.begin() + std::ptrdiff_t(std::min(queue_.size(), max_ready_)));
  }
  cv_work_.notify_all();
}

void Pager::clear_queue() {
  std::lock_guard<std::mutex> lk(mu_);
  for (uint32_t i : queue_) pending_.erase(i);
  queue_.clear();
  ahead_list_.clear();
  cv_done_.notify_all();
}

void Pager::work() {
  // Loading is background work: on a machine whose cores raycast too (a CPU Vulkan driver),
  // the passes and the render thread go first, by `niceness` steps. Linux sets it per thread.
  pid_t tid = pid_t(syscall(SYS_gettid));
  errno = 0;
  int nice_now = getpriority(PRIO_PROCESS, id_t(tid));
  if (errno == 0) setpriority(PRIO_PROCESS, id_t(tid), std::min(19, nice_now + niceness_));
  std::unique_lock<std::mutex> lk(mu_);
  for (;;) {
    cv_work_.wait(lk, [&] { return stop_ || (!queue_.empty() && ready_full_ + loading_ < max_ready_); });
    if (stop_) return;
    if (!ahead_list_.empty()) {
      std::vector<uint32_t> list = std::move(ahead_list_);
      ahead_list_.clear();
      lk.unlock();
      try {
        ahead_(list);
      } catch (...) {  // a hint only: the loads that need it report the error
      }
      lk.lock();
      continue;
    }
    uint32_t index = queue_.front();
    queue_.pop_front();
    ++loading_;
    lk.unlock();
    LoadedBrick b;
    b.index = index;
    std::exception_ptr err;
    auto t0 = Clock::now();
    try {
      load_(index, b);
    } catch (...) {
      err = std::current_exception();
    }
    double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    lk.lock();
    --loading_;
    stats_.load_ms += ms;
    if (err) {
      pending_.erase(index);
      if (!error_) error_ = err;
    } else {
      ++stats_.bricks;
      ready_full_ += b.has_data();
      ready_.push_back(std::move(b));
    }
    cv_done_.notify_all();
  }
}

std::vector<LoadedBrick> Pager::take(size_t max) {
  std::vector<LoadedBrick> out;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (error_) {
      std::exception_ptr e = error_;
      error_ = nullptr;
      std::rethrow_exception(e);
    }
    while (!ready_.empty() && out.size() < max) {
      pending_.erase(ready_.front().index);
      ready_full_ -= ready_.front().has_data();
      out.push_back(std::move(ready_.front()));
      ready_.pop_front();
    }
  }
  cv_work_.notify_all();
  return out;
}

bool Pager::wait_idle(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(mu_);
  // Idle for a waiter: nothing left to load, or nothing that can load before bricks are taken.
  auto done = [&] { return error_ || (loading_ == 0 && (queue_.empty() || ready_full_ >= max_ready_)); };
  if (timeout.count() < 0) {
    cv_done_.wait(lk, done);
    return true;
  }
  return cv_done_.wait_for(lk, timeout, done);
}

bool Pager::idle() const {
  std::lock_guard<std::mutex> lk(mu_);
  return loading_ == 0 && queue_.empty();
}

size_t Pager::ready() const {
  std::lock_guard<std::mutex> lk(mu_);
  return ready_.size();
}

bool Pager::pending(uint32_t index) const {
  std::lock_guard<std::mutex> lk(mu_);
  return pending_.count(index) != 0;
}

std::vector<uint32_t> Pager::pending_list() const {
  std::lock_guard<std::mutex> lk(mu_);
  return std::vector<uint32_t>(pending_.begin(), pending_.end());
}

PagerStats Pager::stats() const {
  std::lock_guard<std::mutex> lk(mu_);
  return stats_;
}

}  // namespace gridleap
