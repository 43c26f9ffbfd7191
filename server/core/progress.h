#pragma once
// A progress bar with ETA on a terminal (stderr), nothing otherwise.
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace gridleap {

class Progress {
 public:
  // enabled: draw at all (the caller passes false for --quiet or JSON output).
  Progress(std::string label, uint64_t total, bool enabled = true);
  ~Progress();
  void add(uint64_t n = 1);  // thread-safe
  void finish();
  static bool stderr_is_terminal();

 private:
  void draw(bool force);
  std::string label_;
  uint64_t total_, done_ = 0;
  bool on_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_;
  std::mutex mu_;
};

}  // namespace gridleap
