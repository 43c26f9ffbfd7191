#pragma once
// Server figures in Prometheus text format (GET /metrics). Counters are atomics; histograms
// take a short lock. One Metrics per server, never a global.
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace gridleap::net {

class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void observe(double v);
  // Lines for `name` with optional labels ("kind=\"first\"").
  void render(std::string& out, const std::string& name, const std::string& labels) const;
  uint64_t count() const;
  // Linear interpolation inside the bucket holding quantile q (coarse; for tests and overlays).
  double quantile(double q) const;

 private:
  std::vector<double> upper_;
  std::vector<uint64_t> counts_;  // per bucket, not cumulative; last is +Inf
  double sum_ = 0;
  uint64_t count_ = 0;
  mutable std::mutex mu_;
};

struct Metrics {
  Metrics();
  std::atomic<int64_t> sessions{0};
  std::atomic<uint64_t> sessions_total{0}, sessions_rejected{0};
  std::atomic<uint64_t> frames_sent{0}, frames_skipped{0}, frames_converged{0};
  std::atomic<uint64_t> passes{0}, bytes_sent{0}, messages_received{0};
  std::atomic<uint64_t> bricks_loaded{0}, bricks_evicted{0};
  std::atomic<uint64_t> renders{0}, render_errors{0};
  std::atomic<int64_t> send_queue_bytes{0};  // bytes waiting in stream send queues
  // Set by the render thread; pool bytes count each device pool once, however many share it.
  std::atomic<uint64_t> working_set_bytes{0}, pool_bytes{0}, pool_resident_bytes{0}, renderers{0};
  std::atomic<uint64_t> cache_hits{0}, cache_misses{0}, cache_bytes{0};     // set on scrape
  // Remote sources' transport, summed over the open datasets (set on scrape).
  std::atomic<uint64_t> fetch_requests{0}, fetch_bytes{0}, fetch_retries{0};
  // The local chunk cache (GRIDLEAP_CHUNK_CACHE), the process's (set on scrape).
  std::atomic<uint64_t> disk_cache_hits{0}, disk_cache_misses{0}, disk_cache_bytes{0};
  std::atomic<double> fetch_seconds{0};
  Histogram first_frame_seconds, converged_seconds, pass_seconds, http_render_seconds;

  void count_http(int status);
  void count_error(const std::string& code);
  std::string prometheus() const;

 private:
  mutable std::mutex mu_;
  std::map<int, uint64_t> http_;
  std::map<std::string, uint64_t> errors_;
};

}  // namespace gridleap::net
