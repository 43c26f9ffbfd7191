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

// A stream session's render state: its slot, its renderer, the scene of the frame under way.
struct RenderService::Stream {
  explicit Stream(std::shared_ptr<SceneSlot> s) : slot(std::move(s)) {}
  enum class Mode { Idle, Moving, Still };
  std::shared_ptr<SceneSlot> slot;
  std::unique_ptr<FrameRenderer> renderer;
  std::string renderer_dataset;
  StreamScene cur;
  Mode mode = Mode::Idle;
  bool cold = false;  // the renderer has begun no frame yet
  int passes = 0;
  int limit = 1;  // passes of the frame under way
  bool frame_done = true;
  bool closed = false;
  uint64_t skipped = 0;
  uint64_t working_set_bytes = 0;
};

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

std::shared_ptr<SceneSlot> RenderService::open_stream(std::weak_ptr<StreamSink> sink) {
  std::lock_guard lk(mu_);
  auto slot = std::make_shared<SceneSlot>(std::move(sink), wake_, next_id_++);
  opened_.push_back(slot);
  return slot;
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

bool RenderService::ready(Stream& j, const SceneSlot::State& st, Clock::time_point now,
                          Clock::time_point* deadline) {
  if (st.closed) return true;
  if (!st.has_dataset) return false;
  if (st.gen != j.cur.gen) return true;
  if (j.mode == Stream::Mode::Moving && j.frame_done) {
    auto t = j.cur.change_time + std::chrono::milliseconds(j.cur.options.settle_ms);
    if (now >= t) return true;
    *deadline = std::min(*deadline, t);
    return false;
  }
  return j.mode == Stream::Mode::Still && !j.frame_done;
}

void RenderService::begin(Stream& j, bool moving) {
  const auto& s = j.cur;
  FrameParams p;
  double scale = moving ? s.options.moving_scale : 1.0;
  p.width = std::max(1, int(std::lround(s.width * scale)));
  p.height = std::max(1, int(std::lround(s.height * scale)));
  p.shading = s.options.shading;
  p.modes = s.options.modes;
  p.max_passes = moving ? s.options.moving_passes : s.options.max_passes;
  if (j.cold && s.options.preview > 1) {
    // The preview comes on top of the frame's passes: a moving frame still gets its own.
    p.preview = s.options.preview;
    p.max_passes += 1;
  }
  j.cold = false;
  j.limit = p.max_passes;
  j.mode = moving ? Stream::Mode::Moving : Stream::Mode::Still;
  j.passes = 0;
  j.frame_done = false;
  j.renderer->begin_frame(s.camera, s.tf, p);
}

void RenderService::send(Stream& j, bool converged, const PassStats& ps, double pass_ms) {
  auto sink = j.slot->sink();
  if (!sink) return;
  const ImageRGBA& img = j.renderer->image();
  const float bg[3] = {0, 0, 0};
  bool moving = j.mode == Stream::Mode::Moving;
  bool png = converged && !moving && j.cur.options.still_png;
  int q = moving ? j.cur.options.quality_moving : j.cur.options.quality_still;
  std::vector<uint8_t> payload = png ? encode_png(img, bg) : encode_jpeg(img, bg, q);
  FrameHeader h;
  h.input = j.cur.input;
  h.pass = uint16_t(std::min(j.passes, 65535));
  h.flags = uint16_t((converged && !moving ? kFlagConverged : 0) | (moving ? kFlagMoving : 0));
  h.width = uint32_t(img.width);
  h.height = uint32_t(img.height);
  h.codec = png ? Codec::Png : Codec::Jpeg;
  h.quality = uint8_t(png ? 0 : q);
  h.server_time_us = unix_us();
  h.render_us = uint32_t(std::min(pass_ms * 1000.0, 4.0e9));
  auto f = std::make_shared<OutFrame>();
  f->bytes = encode_frame(h, payload.data(), payload.size());
  f->gen = j.cur.gen;
  f->input = j.cur.input;
  f->converged = converged && !moving;
  f->change_time = j.cur.change_time;
  f->stats = {{"type", "stats"},
              {"input", j.cur.input},
              {"pass", j.passes},
              {"converged", f->converged},
              {"moving", moving},
              {"width", img.width},
              {"height", img.height},
              {"pass_ms", pass_ms},
              {"frame_ms", ms_since(j.cur.change_time)},
              {"working_set_bricks", ps.working_set_bricks},
              {"working_set_bytes", ps.working_set_bytes},
              {"bricks_loaded", ps.bricks_loaded},
              {"skipped", j.skipped}};
  CacheStats c = j.renderer->source().cache_stats();
  f->stats["cache"] = {{"hits", c.hits}, {"misses", c.misses}, {"bytes", c.bytes}, {"capacity", c.capacity}};
  j.skipped = 0;
  sink->deliver_frame(std::move(f));
}

void RenderService::fail(Stream& j, const char* code, const std::string& msg) {
  j.mode = Stream::Mode::Idle;
  j.frame_done = true;
  metrics_.render_errors++;
  if (auto sink = j.slot->sink()) sink->deliver_error(code, msg);
}

bool RenderService::start_frame(Stream& j, bool fresh) {
  try {
    if (fresh) {
      if (!j.renderer || j.renderer_dataset != j.cur.dataset) {
        j.renderer.reset();
        j.renderer_dataset.clear();
        j.renderer = make_renderer(catalog_.source(j.cur.dataset), cfg_);
        j.renderer_dataset = j.cur.dataset;
        j.cold = true;
      }
      begin(j, j.cur.moving);
    } else if (j.mode == Stream::Mode::Moving && j.frame_done) {
      begin(j, false);  // the view has settled: sharpen
    }
  } catch (const UsageError& e) {
    fail(j, "bad_message", e.what());
    return false;
  } catch (const std::exception& e) {
    fail(j, "render_failed", e.what());
    return false;
  }
  return true;
}

void RenderService::step(Stream& j) {
  bool fresh = false;
  if (auto s = j.slot->newer_than(j.cur.gen)) {
    j.cur = std::move(*s);
    fresh = true;
  }
  if (!start_frame(j, fresh)) return;
  PassStats ps;
  bool converged = false;
  auto t0 = Clock::now();
  try {
    converged = j.renderer->pass(&ps);
  } catch (const std::exception& e) {
    // A corrupt brick or a device failure fails this frame; the session waits for the next update.
    fail(j, "render_failed", std::string("frame failed: ") + e.what());
    return;
  }
  double ms = ms_since(t0);
  account(ps, ms);
  j.working_set_bytes = ps.working_set_bytes;
  j.passes++;
  bool done = converged || j.passes >= j.limit;
  j.frame_done = done;
  bool stale = j.slot->state().gen != j.cur.gen;
  auto sink = j.slot->sink();
  // Skip a pass nobody will see: the client is behind, or a newer update already cancelled it.
  if ((!done && (stale || (sink && sink->congested()))) || (done && stale && j.mode == Stream::Mode::Moving)) {
    j.skipped++;
    metrics_.frames_skipped++;
    return;
  }
  try {
    send(j, converged || (done && j.mode == Stream::Mode::Still), ps, ms);
  } catch (const std::exception& e) {
    fail(j, "render_failed", std::string("encoding failed: ") + e.what());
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
    {
      std::lock_guard lk(mu_);
      if (stop_) break;
      while (!http_queue_.empty()) {
        http_active_.push_back(std::move(http_queue_.front()));
        http_queue_.pop_front();
      }
      for (auto& s : opened_) streams_.push_back(std::make_unique<Stream>(std::move(s)));
      opened_.clear();
    }
    auto now = Clock::now();
    auto deadline = now + std::chrono::hours(1);
    std::vector<Stream*> fresh, rest;
    for (auto& j : streams_) {
      SceneSlot::State st = j->slot->state();
      if (!ready(*j, st, now, &deadline)) continue;
      if (st.closed) {
        j->closed = true;
        // Renderers die on the thread that owns them. A closed session's renderer joins the
        // idle ones (at most kMaxIdleHttpRenderers): it keeps the device's shared brick pool, and
        // with it the bricks the session loaded, warm for the next session on the dataset.
        if (j->renderer) release_http_renderer(j->renderer_dataset, std::move(j->renderer));
      } else {
        (st.gen != j->cur.gen ? fresh : rest).push_back(j.get());
      }
    }
    streams_.erase(std::remove_if(streams_.begin(), streams_.end(), [](auto& j) { return j->closed; }),
                   streams_.end());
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
    run_round(fresh, rest, &rr);
  }
  drain();
}

// Interaction first, then one refinement pass each, rotating the order; then a pass of each
// HTTP render.
void RenderService::run_round(std::vector<Stream*>& fresh, std::vector<Stream*>& rest, size_t* rr) {
  if (!rest.empty()) std::rotate(rest.begin(), rest.begin() + ((*rr)++ % rest.size()), rest.end());
  for (auto* j : fresh) step(*j);
  for (auto* j : rest) step(*j);
  for (size_t i = 0; i < http_active_.size();) {
    if (step_http(*http_active_[i]))
      http_active_.erase(http_active_.begin() + i);
    else
      ++i;
  }
  uint64_t ws = 0, n = 0;
  for (auto& j : streams_)
    if (j->renderer) {
      ws += j->working_set_bytes;
      n++;
    }
  n += http_idle_.size() + http_active_.size();
  metrics_.working_set_bytes = ws;
  metrics_.renderers = n;
  metrics_.pool_bytes = n * cfg_.pool_mb * (1ull << 20);
}

// Draining: answer waiting renders, drop renderers on this thread.
void RenderService::drain() {
  std::deque<std::unique_ptr<HttpJob>> queued;
  {
    std::lock_guard lk(mu_);
    queued.swap(http_queue_);
    opened_.clear();
  }
  for (auto& h : http_active_) queued.push_back(std::move(h));
  http_active_.clear();
  for (auto& h : queued) {
    RenderResult r;
    r.status = 503;
    r.error = "server shutting down";
    h->done(std::move(r));
  }
  streams_.clear();
  http_idle_.clear();
}

}  // namespace gridleap::net
