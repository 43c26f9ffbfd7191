#include "core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace gridleap {

bool Progress::stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, uint64_t total, bool enabled)
    : label_(std::move(label)), total_(total), on_(enabled && stderr_is_terminal()) {
  start_ = last_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

void Progress::add(uint64_t n) {
  std::lock_guard<std::mutex> lk(mu_);
  done_ += n;
  draw(false);
}

void Progress::finish() {
  std::lock_guard<std::mutex> lk(mu_);
  if (finished_) return;
  finished_ = true;
  if (on_) {
    draw(true);
    std::fputc('\n', stderr);
  }
}

void Progress::draw(bool force) {
  if (!on_) return;
  auto now = std::chrono::steady_clock::now();
  if (!force && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  double frac = total_ ? double(done_) / double(total_) : 1.0;
  if (frac > 1) frac = 1;
  double elapsed = std::chrono::duration<double>(now - start_).count();
  double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0;
  const int width = 30;
  int filled = int(frac * width);
  std::string bar(filled, '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %5.1f%%  %llu/%llu  %.0fs elapsed, ETA %.0fs ", label_.c_str(),
               bar.c_str(), frac * 100, (unsigned long long)done_, (unsigned long long)total_,
               elapsed, eta);
  std::fflush(stderr);
}

}  // namespace gridleap
