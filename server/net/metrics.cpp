#include "net/metrics.h"

#include <algorithm>
#include <cstdio>

namespace gridleap::net {

namespace {
std::vector<double> latency_buckets() {
  return {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
}
std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}
void line(std::string& out, const std::string& name, const std::string& labels, double v) {
  out += name;
  if (!labels.empty()) out += "{" + labels + "}";
  out += " " + num(v) + "\n";
}
void head(std::string& out, const std::string& name, const char* type, const char* help) {
  out += "# HELP " + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
}
}  // namespace

Histogram::Histogram(std::vector<double> upper_bounds)
    : upper_(std::move(upper_bounds)), counts_(upper_.size() + 1, 0) {}

void Histogram::observe(double v) {
  std::lock_guard lk(mu_);
  size_t i = std::lower_bound(upper_.begin(), upper_.end(), v) - upper_.begin();
  counts_[i]++;
  sum_ += v;
  count_++;
}

uint64_t Histogram::count() const {
  std::lock_guard lk(mu_);
  return count_;
}

double Histogram::quantile(double q) const {
  std::lock_guard lk(mu_);
  if (!count_) return 0;
  double target = q * double(count_), acc = 0;
  for (size_t i = 0; i < counts_.size(); ++i) {
    if (acc + counts_[i] >= target && counts_[i]) {
      double lo = i ? upper_[i - 1] : 0, hi = i < upper_.size() ? upper_[i] : upper_.back();
      return lo + (hi - lo) * (target - acc) / double(counts_[i]);
    }
    acc += counts_[i];
  }
  return upper_.back();
}

void Histogram::render(std::string& out, const std::string& name, const std::string& labels) const {
  std::lock_guard lk(mu_);
  std::string sep = labels.empty() ? "" : labels + ",";
  uint64_t acc = 0;
  for (size_t i = 0; i < counts_.size(); ++i) {
    acc += counts_[i];
    std::string le = i < upper_.size() ? num(upper_[i]) : "+Inf";
    line(out, name + "_bucket", sep + "le=\"" + le + "\"", double(acc));
  }
  line(out, name + "_sum", labels, sum_);
  line(out, name + "_count", labels, double(count_));
}

Metrics::Metrics()
    : first_frame_seconds(latency_buckets()),
      converged_seconds(latency_buckets()),
      pass_seconds(latency_buckets()),
      http_render_seconds(latency_buckets()) {}

void Metrics::count_http(int status) {
  std::lock_guard lk(mu_);
  http_[status]++;
}

void Metrics::count_error(const std::string& code) {
  std::lock_guard lk(mu_);
  errors_[code]++;
}

std::string Metrics::prometheus() const {
  std::string o;
  auto gauge = [&](const char* n, const char* help, double v) {
    head(o, n, "gauge", help);
    line(o, n, "", v);
  };
  auto counter = [&](const char* n, const char* help, double v) {
    head(o, n, "counter", help);
    line(o, n, "", v);
  };
  gauge("gridleap_sessions", "open stream sessions", double(sessions.load()));
  counter("gridleap_sessions_total", "stream sessions accepted", double(sessions_total.load()));
  counter("gridleap_sessions_rejected_total", "stream sessions refused (limit or token)",
          double(sessions_rejected.load()));
  counter("gridleap_frames_sent_total", "binary frames sent", double(frames_sent.load()));
  counter("gridleap_frames_converged_total", "converged stills sent", double(frames_converged.load()));
  counter("gridleap_frames_skipped_total", "passes not sent because the client was behind",
          double(frames_skipped.load()));
  counter("gridleap_passes_total", "renderer passes run", double(passes.load()));
  counter("gridleap_bytes_sent_total", "WebSocket payload bytes sent", double(bytes_sent.load()));
  counter("gridleap_messages_received_total", "client messages received",
          double(messages_received.load()));
  counter("gridleap_bricks_paged_total", "bricks uploaded to brick pools", double(bricks_loaded.load()));
  counter("gridleap_bricks_evicted_total", "bricks evicted from brick pools",
          double(bricks_evicted.load()));
  counter("gridleap_renders_total", "POST /api/v1/render frames made", double(renders.load()));
  counter("gridleap_render_errors_total", "frames that failed", double(render_errors.load()));
  gauge("gridleap_send_queue_bytes", "bytes waiting in stream send queues",
        double(send_queue_bytes.load()));
  gauge("gridleap_renderers", "live renderers (one per stream session, plus HTTP)", double(renderers.load()));
  gauge("gridleap_pool_working_set_bytes", "brick bytes the last pass of each renderer used, summed",
        double(working_set_bytes.load()));
  gauge("gridleap_pool_capacity_bytes", "bytes of the device brick pools the renderers share, each pool once",
        double(pool_bytes.load()));
  gauge("gridleap_pool_resident_bytes", "bytes of those pools' slots that hold a brick",
        double(pool_resident_bytes.load()));
  double occ = pool_bytes.load() ? double(pool_resident_bytes.load()) / double(pool_bytes.load()) : 0;
  gauge("gridleap_pool_occupancy_ratio", "pool slots holding a brick over all slots", occ);
  double h = double(cache_hits.load()), m = double(cache_misses.load());
  gauge("gridleap_cache_hit_ratio", "host brick cache hits over lookups, all datasets",
        h + m > 0 ? h / (h + m) : 0);
  counter("gridleap_cache_hits_total", "host brick cache hits", h);
  counter("gridleap_cache_misses_total", "host brick cache misses", m);
  gauge("gridleap_cache_bytes", "host brick cache bytes held, all datasets", double(cache_bytes.load()));
  counter("gridleap_fetch_requests_total", "HTTP and S3 requests of remote sources (retries included)",
          double(fetch_requests.load()));
  counter("gridleap_fetch_bytes_total", "body bytes fetched from remote sources", double(fetch_bytes.load()));
  counter("gridleap_fetch_retries_total", "remote requests retried", double(fetch_retries.load()));
  counter("gridleap_fetch_seconds_total", "remote request latency, summed over requests (mean: over requests)",
          fetch_seconds.load());
  counter("gridleap_disk_cache_hits_total", "remote reads served by the local chunk cache instead",
          double(disk_cache_hits.load()));
  counter("gridleap_disk_cache_misses_total", "remote reads the local chunk cache did not hold",
          double(disk_cache_misses.load()));
  gauge("gridleap_disk_cache_bytes", "bytes in the local chunk cache folder", double(disk_cache_bytes.load()));
  head(o, "gridleap_frame_latency_seconds", "histogram",
       "from a client update to its first frame (kind=first) and to its converged still (kind=converged)");
  first_frame_seconds.render(o, "gridleap_frame_latency_seconds", "kind=\"first\"");
  converged_seconds.render(o, "gridleap_frame_latency_seconds", "kind=\"converged\"");
  head(o, "gridleap_pass_seconds", "histogram", "render thread time per pass");
  pass_seconds.render(o, "gridleap_pass_seconds", "");
  head(o, "gridleap_http_render_seconds", "histogram", "POST /api/v1/render, request to response");
  http_render_seconds.render(o, "gridleap_http_render_seconds", "");
  std::lock_guard lk(mu_);
  head(o, "gridleap_http_responses_total", "counter", "HTTP responses by status");
  for (auto& [code, n] : http_) line(o, "gridleap_http_responses_total", "code=\"" + std::to_string(code) + "\"", double(n));
  head(o, "gridleap_errors_total", "counter", "error messages sent to streams, by code");
  for (auto& [code, n] : errors_) line(o, "gridleap_errors_total", "code=\"" + code + "\"", double(n));
  return o;
}

}  // namespace gridleap::net
