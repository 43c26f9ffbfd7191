#include "render/frame_renderer.h"

#include <sys/resource.h>

#include <algorithm>

#include "core/error.h"

namespace gridleap {

const char* pool_layout_name(PoolLayout l) {
  switch (l) {
    case PoolLayout::Auto: return "auto";
    case PoolLayout::TexelBuffer: return "buffer";
    case PoolLayout::Atlas: return "atlas";
  }
  return "auto";
}

PoolLayout parse_pool_layout(const std::string& s, const std::string& what) {
  if (s == "auto") return PoolLayout::Auto;
  if (s == "buffer") return PoolLayout::TexelBuffer;
  if (s == "atlas") return PoolLayout::Atlas;
  throw UsageError(what + " '" + s + "': must be auto, buffer or atlas");
}

double process_cpu_ms() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  auto ms = [](const timeval& t) { return double(t.tv_sec) * 1e3 + double(t.tv_usec) / 1e3; };
  return ms(ru.ru_utime) + ms(ru.ru_stime);
}

nlohmann::json PassStats::to_json() const {
  return {
      {"raycast_ms", raycast_ms},
      {"readback_ms", readback_ms},
      {"io_ms", io_ms},
      {"decompress_ms", decompress_ms},
      {"upload_ms", upload_ms},
      {"load_ms", load_ms},
      {"page_wait_ms", page_wait_ms},
      {"cpu_ms", cpu_ms},
      {"classify_ms", classify_ms},
      {"bounds_ms", bounds_ms},
      {"total_ms", total_ms},
      {"bricks_requested", bricks_requested},
      {"requests_dropped", requests_dropped},
      {"bricks_loaded", bricks_loaded},
      {"bricks_evicted", bricks_evicted},
      {"working_set_bricks", working_set_bricks},
      {"working_set_bytes", working_set_bytes},
      {"cache_hits", cache_hits},
      {"cache_misses", cache_misses},
      {"rays_finished", rays_finished},
      {"samples", samples},
  };
}

void PassStats::accumulate(const PassStats& o) {
  raycast_ms += o.raycast_ms;
  readback_ms += o.readback_ms;
  io_ms += o.io_ms;
  decompress_ms += o.decompress_ms;
  upload_ms += o.upload_ms;
  load_ms += o.load_ms;
  page_wait_ms += o.page_wait_ms;
  cpu_ms += o.cpu_ms;
  classify_ms += o.classify_ms;
  bounds_ms += o.bounds_ms;
  total_ms += o.total_ms;
  bricks_requested += o.bricks_requested;
  requests_dropped += o.requests_dropped;
  bricks_loaded += o.bricks_loaded;
  bricks_evicted += o.bricks_evicted;
  // The working set is a size, not a flow: the frame's is the largest any pass had.
  working_set_bricks = std::max(working_set_bricks, o.working_set_bricks);
  working_set_bytes = std::max(working_set_bytes, o.working_set_bytes);
  cache_hits += o.cache_hits;
  cache_misses += o.cache_misses;
  rays_finished += o.rays_finished;
  samples += o.samples;
}

nlohmann::json FrameStats::to_json() const {
  nlohmann::json pp = nlohmann::json::array();
  for (const auto& p : per_pass) pp.push_back(p.to_json());
  return {{"converged", converged}, {"passes", passes}, {"total", total.to_json()},
          {"per_pass", std::move(pp)}};
}

FrameStats render_frame(FrameRenderer& r, const Camera& cam, const TransferFunction& tf,
                        const FrameParams& p) {
  FrameStats fs;
  r.begin_frame(cam, tf, p);
  while (fs.passes < p.max_passes) {
    PassStats ps;
    bool done = r.pass(&ps);
    ++fs.passes;
    fs.total.accumulate(ps);
    fs.per_pass.push_back(ps);
    if (done) {
      fs.converged = true;
      break;
    }
  }
  return fs;
}

}  // namespace gridleap
