#include "net/render_service.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "net/protocol.h"

namespace gridleap::net {

namespace {
double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}
uint64_t unix_us() {
  return uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count());
}
constexpr size_t kMaxIdleHttpRenderers = 4;
}  // namespace

// --- StreamJob (network side) ---

void StreamJob::update(uint32_t input, bool moving, const std::function<void(Scene&)>& f) {
  {
    std::lock_guard lk(mu_);
    f(want_);
    want_.gen++;
    if (input) want_.input = input;
    want_.moving = moving;
    want_.change_time = Clock::now();
  }
  wake_->notify();
}

void StreamJob::set_dataset(const std::string& id, uint32_t input) {
  update(input, false, [&](Scene& s) { s.dataset = id; });
}
void StreamJob::set_camera(const Camera& c, uint32_t input, bool moving) {
  update(input, moving, [&](Scene& s) { s.camera = c; });
}
void StreamJob::set_tf(const TransferFunction& tf, uint32_t input, bool moving) {
  update(input, moving, [&](Scene& s) { s.tf = tf; });
}
void StreamJob::set_viewport(int w, int h, uint32_t input) {
  update(input, true, [&](Scene& s) {
    s.width = w;
    s.height = h;
  });
}
void StreamJob::set_options(const StreamOptions& o, uint32_t input) {
  update(input, false, [&](Scene& s) { s.options = o; });
}
StreamOptions StreamJob::options() const {
  std::lock_guard lk(mu_);
  return want_.options;
}
bool StreamJob::has_dataset() const {
  std::lock_guard lk(mu_);
  return !want_.dataset.empty();
}
void StreamJob::close() {
  {
    std::lock_guard lk(mu_);
    closed_ = true;
  }
  wake_->notify();
}

// --- RenderService ---

RenderService::RenderService(Catalog& catalog, Metrics& metrics, RendererConfig cfg,
                             size_t max_http_queue)
    : catalog_(catalog), metrics_(metrics), cfg_(cfg), max_http_queue_(max_http_queue) {}

RenderService::~RenderService() { stop(); }

void RenderService::start() {
  std::lock_guard lk(mu_);
  if (running_) return;
  stop_ = false;
  running_ = true;
  thread_ = std::thread([this] { loop(); });
}

bool RenderService::running() const {
  std::lock_guard lk(const_cast<std::mutex&>(mu_));
  return running_ && !stop_;
}

void RenderService::stop() {
  {
    std::lock_guard lk(mu_);
    if (!running_) return;
    stop_ = true;
  }
  wake_->notify();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lk(mu_);
  running_ = false;
}

std::shared_ptr<StreamJob> RenderService::open_stream(std::weak_ptr<StreamSink> sink) {
  std::lock_guard lk(mu_);
  auto j = std::make_shared<StreamJob>(std::move(sink), wake_, next_id_++);
  jobs_.push_back(j);
  return j;
}

bool RenderService::submit(RenderRequest req, std::function<void(RenderResult)> done) {
  {
    std::lock_guard lk(mu_);
    if (stop_ || !running_ || http_queue_.size() + http_active_.size() >= max_http_queue_) return false;
    auto h = std::make_unique<HttpJob>();
    h->req = std::move(req);
    h->done = std::move(done);
    http_queue_.push_back(std::move(h));
  }
  wake_->notify();
  return true;
}

void RenderService::account(const PassStats& s, double ms) {
  metrics_.passes++;
  metrics_.bricks_loaded += s.bricks_loaded;
  metrics_.bricks_evicted += s.bricks_evicted;
  metrics_.pass_seconds.observe(ms / 1000.0);
}

bool RenderService::ready(StreamJob& j, Clock::time_point now, Clock::time_point* deadline) {
  std::lock_guard lk(j.mu_);
  if (j.closed_) return true;
  if (j.want_.dataset.empty()) return false;
  if (j.want_.gen != j.cur_.gen) return true;
  if (j.mode_ == StreamJob::Mode::Moving && j.frame_done_) {
    auto t = j.cur_.change_time + std::chrono::milliseconds(j.cur_.options.settle_ms);
    if (now >= t) return true;
    *deadline = std::min(*deadline, t);
    return false;
  }
  return j.mode_ == StreamJob::Mode::Still && !j.frame_done_;
}

void RenderService::begin(StreamJob& j, bool moving) {
  const auto& s = j.cur_;
  FrameParams p;
  double scale = moving ? s.options.moving_scale : 1.0;
  p.width = std::max(1, int(std::lround(s.width * scale)));
  p.height = std::max(1, int(std::lround(s.height * scale)));
  p.shading = s.options.shading;
  p.max_passes = moving ? s.options.moving_passes : s.options.max_passes;
  if (j.cold_ && s.options.preview > 1) {
    // The preview comes on top of the frame's passes: a moving frame still gets its own.
    p.preview = s.options.preview;
    p.max_passes += 1;
  }
  j.cold_ = false;
  j.limit_ = p.max_passes;
  j.mode_ = moving ? StreamJob::Mode::Moving : StreamJob::Mode::Still;
  j.passes_ = 0;
  j.frame_done_ = false;
  j.renderer_->begin_frame(s.camera, s.tf, p);
}

void RenderService::send(StreamJob& j, bool converged, const PassStats& ps, double pass_ms) {
  auto sink = j.sink_.lock();
  if (!sink) return;
  const ImageRGBA& img = j.renderer_->image();
  const float bg[3] = {0, 0, 0};
  bool moving = j.mode_ == StreamJob::Mode::Moving;
  bool png = converged && !moving && j.cur_.options.still_png;
  int q = moving ? j.cur_.options.quality_moving : j.cur_.options.quality_still;
  std::vector<uint8_t> payload = png ? encode_png(img, bg) : encode_jpeg(img, bg, q);
  FrameHeader h;
  h.input = j.cur_.input;
  h.pass = uint16_t(std::min(j.passes_, 65535));
  h.flags = uint16_t((converged && !moving ? kFlagConverged : 0) | (moving ? kFlagMoving : 0));
  h.width = uint32_t(img.width);
  h.height = uint32_t(img.height);
  h.codec = png ? Codec::Png : Codec::Jpeg;
  h.quality = uint8_t(png ? 0 : q);
  h.server_time_us = unix_us();
  h.render_us = uint32_t(std::min(pass_ms * 1000.0, 4.0e9));
  auto f = std::make_shared<OutFrame>();
  f->bytes = encode_frame(h, payload.data(), payload.size());
  f->gen = j.cur_.gen;
  f->input = j.cur_.input;
  f->converged = converged && !moving;
  f->change_time = j.cur_.change_time;
  f->stats = {{"type", "stats"},
              {"input", j.cur_.input},
              {"pass", j.passes_},
              {"converged", f->converged},
              {"moving", moving},
              {"width", img.width},
              {"height", img.height},
              {"pass_ms", pass_ms},
              {"frame_ms", ms_since(j.cur_.change_time)},
              {"working_set_bricks", ps.working_set_bricks},
              {"working_set_bytes", ps.working_set_bytes},
              {"bricks_loaded", ps.bricks_loaded},
              {"skipped", j.skipped_}};
  CacheStats c = j.renderer_->source().cache_stats();
  f->stats["cache"] = {{"hits", c.hits}, {"misses", c.misses}, {"bytes", c.bytes},
                       {"capacity", c.capacity}};
  j.skipped_ = 0;
  sink->deliver_frame(std::move(f));
}

void RenderService::step(StreamJob& j) {
  bool fresh = false;
  {
    std::lock_guard lk(j.mu_);
    if (j.want_.gen != j.cur_.gen) {
      j.cur_ = j.want_;
      fresh = true;
    }
  }
  auto sink = j.sink_.lock();
  auto fail = [&](const char* code, const std::string& msg) {
    j.mode_ = StreamJob::Mode::Idle;
    j.frame_done_ = true;
    metrics_.render_errors++;
    if (sink) sink->deliver_error(code, msg);
  };
  try {
    if (fresh) {
      if (!j.renderer_ || j.renderer_dataset_ != j.cur_.dataset) {
        j.renderer_.reset();
        j.renderer_dataset_.clear();
        j.renderer_ = make_renderer(catalog_.source(j.cur_.dataset), cfg_);
        j.renderer_dataset_ = j.cur_.dataset;
        j.cold_ = true;
      }
      begin(j, j.cur_.moving);
    } else if (j.mode_ == StreamJob::Mode::Moving && j.frame_done_) {
      begin(j, false);  // the view has settled: sharpen
    }
  } catch (const UsageError& e) {
    fail("bad_message", e.what());
    return;
  } catch (const std::exception& e) {
    fail("render_failed", e.what());
    return;
  }
  PassStats ps;
  bool converged = false;
  auto t0 = Clock::now();
  try {
    converged = j.renderer_->pass(&ps);
  } catch (const std::exception& e) {
    // A corrupt brick or a device failure fails this frame; the session waits for the next update.
    fail("render_failed", std::string("frame failed: ") + e.what());
    return;
  }
  double ms = ms_since(t0);
  account(ps, ms);
  j.working_set_bytes_ = ps.working_set_bytes;
  j.passes_++;
  bool done = converged || j.passes_ >= j.limit_;
  j.frame_done_ = done;
  bool stale;
  {
    std::lock_guard lk(j.mu_);
    stale = j.want_.gen != j.cur_.gen;
  }
  // Skip a pass nobody will see: the client is behind, or a newer update already cancelled it.
  if (!done && (stale || (sink && sink->congested()))) {
    j.skipped_++;
    metrics_.frames_skipped++;
    return;
  }
  if (done && stale && j.mode_ == StreamJob::Mode::Moving) {
    j.skipped_++;
    metrics_.frames_skipped++;
    return;
  }
  try {
    send(j, converged || (done && j.mode_ == StreamJob::Mode::Still), ps, ms);
  } catch (const std::exception& e) {
    fail("render_failed", std::string("encoding failed: ") + e.what());
  }
}

std::unique_ptr<FrameRenderer> RenderService::http_renderer(const std::string& dataset) {
  for (auto it = http_idle_.begin(); it != http_idle_.end(); ++it)
    if (it->first == dataset) {
      auto r = std::move(it->second);
      http_idle_.erase(it);
      return r;
    }
  return make_renderer(catalog_.source(dataset), cfg_);
}

void RenderService::release_http_renderer(const std::string& dataset, std::unique_ptr<FrameRenderer> r) {
  if (!r) return;
  http_idle_.emplace_back(dataset, std::move(r));
  if (http_idle_.size() > kMaxIdleHttpRenderers) http_idle_.erase(http_idle_.begin());
}

bool RenderService::step_http(HttpJob& h) {
  RenderResult res;
  try {
    if (!h.begun) {
      h.renderer = http_renderer(h.req.dataset);
      h.renderer->begin_frame(h.req.camera, h.req.tf, h.req.params);
      h.begun = true;
    }
    PassStats ps;
    auto t0 = Clock::now();
    bool conv = h.renderer->pass(&ps);
    double ms = ms_since(t0);
    account(ps, ms);
    h.stats.passes++;
    h.stats.per_pass.push_back(ps);
    h.stats.total.accumulate(ps);
    h.stats.converged = conv;
    if (!conv && h.stats.passes < h.req.params.max_passes) return false;
    const ImageRGBA& img = h.renderer->image();
    res.bytes = encode_image(img, h.req.format, h.req.background, h.req.quality);
    res.content_type = h.req.format == ImageFormat::Png    ? "image/png"
                       : h.req.format == ImageFormat::Jpeg ? "image/jpeg"
                                                           : "image/x-exr";
    res.stats = std::move(h.stats);
    metrics_.renders++;
    release_http_renderer(h.req.dataset, std::move(h.renderer));
  } catch (const UsageError& e) {
    res = {};
    res.status = 400;
    res.error = e.what();
  } catch (const std::exception& e) {
    res = {};
    res.status = 500;
    res.error = std::string("render failed: ") + e.what();
    metrics_.render_errors++;
    h.renderer.reset();  // its state after a failed pass is not trusted again
  }
  metrics_.http_render_seconds.observe(ms_since(h.t0) / 1000.0);
  h.done(std::move(res));
  return true;
}

void RenderService::loop() {
  size_t rr = 0;  // rotates who goes first among equals
  for (;;) {
    // Snapshot the wake counter before scanning: an update that lands during the scan then
    // leaves events != seen, so the idle wait below returns at once instead of sleeping on it.
    uint64_t seen;
    {
      std::lock_guard wl(wake_->mu);
      seen = wake_->events;
    }
    std::vector<std::shared_ptr<StreamJob>> jobs;
    {
      std::lock_guard lk(mu_);
      if (stop_) break;
      while (!http_queue_.empty()) {
        http_active_.push_back(std::move(http_queue_.front()));
        http_queue_.pop_front();
      }
      jobs = jobs_;
    }
    auto now = Clock::now();
    auto deadline = now + std::chrono::hours(1);
    std::vector<std::shared_ptr<StreamJob>> fresh, rest, closed;
    for (auto& j : jobs) {
      if (!ready(*j, now, &deadline)) continue;
      bool is_closed, is_fresh;
      {
        std::lock_guard lk(j->mu_);
        is_closed = j->closed_;
        is_fresh = j->want_.gen != j->cur_.gen;
      }
      (is_closed ? closed : is_fresh ? fresh : rest).push_back(j);
    }
    if (!closed.empty()) {
      // Renderers die on the thread that owns them. A closed session's renderer joins the idle
      // ones (at most kMaxIdleHttpRenderers): it keeps the device's shared brick pool, and with
      // it the bricks the session loaded, warm for the next session on the dataset.
      for (auto& j : closed)
        if (j->renderer_) release_http_renderer(j->renderer_dataset_, std::move(j->renderer_));
      std::lock_guard lk(mu_);
      jobs_.erase(std::remove_if(jobs_.begin(), jobs_.end(),
                                 [&](auto& j) {
                                   return std::find(closed.begin(), closed.end(), j) != closed.end();
                                 }),
                  jobs_.end());
    }
    if (fresh.empty() && rest.empty() && http_active_.empty()) {
      bool pending = false;
      {
        std::lock_guard jl(mu_);
        pending = stop_ || !http_queue_.empty();
      }
      std::unique_lock lk(wake_->mu);
      if (!pending) wake_->cv.wait_until(lk, deadline, [&] { return wake_->events != seen; });
      continue;
    }
    // Interaction first, then one refinement pass each, rotating the order.
    if (!rest.empty()) std::rotate(rest.begin(), rest.begin() + (rr++ % rest.size()), rest.end());
    for (auto& j : fresh) step(*j);
    for (auto& j : rest) step(*j);
    for (size_t i = 0; i < http_active_.size();) {
      if (step_http(*http_active_[i]))
        http_active_.erase(http_active_.begin() + i);
      else
        ++i;
    }
    uint64_t ws = 0, n = 0;
    for (auto& j : jobs)
      if (j->renderer_) {
        ws += j->working_set_bytes_;
        n++;
      }
    n += http_idle_.size() + http_active_.size();
    metrics_.working_set_bytes = ws;
    metrics_.renderers = n;
    metrics_.pool_bytes = n * cfg_.pool_mb * (1ull << 20);
  }
  // Draining: answer waiting renders, drop renderers on this thread.
  std::deque<std::unique_ptr<HttpJob>> queued;
  {
    std::lock_guard lk(mu_);
    queued.swap(http_queue_);
  }
  for (auto& h : http_active_) queued.push_back(std::move(h));
  http_active_.clear();
  for (auto& h : queued) {
    RenderResult r;
    r.status = 503;
    r.error = "server shutting down";
    h->done(std::move(r));
  }
  std::vector<std::shared_ptr<StreamJob>> jobs;
  {
    std::lock_guard lk(mu_);
    jobs.swap(jobs_);
  }
  for (auto& j : jobs) j->renderer_.reset();
  http_idle_.clear();
}

}  // namespace gridleap::net
