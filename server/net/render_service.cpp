#include "net/render_service.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "net/protocol.h"
#include "store/transport_figures.h"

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
// How often the render thread looks again at renderers whose bricks are loading.
constexpr auto kPagerPoll = std::chrono::milliseconds(3);
// A pass pauses for another session's frame only when that frame has had this much less render
// time: sessions with frames of like cost take turns by whole pieces, not every piece.
constexpr double kOvertakeMs = 20.0;
// A session ready this long without a pass goes first for about kStarvedTurnMs, however long
// its frame has run: a session beside one that keeps the render thread busy still gets about a
// tenth of it, so it goes on paging and showing frames. (Other turns pause at the first
// submission boundary, a few milliseconds, where another session deserves the thread.)
constexpr auto kStarved = std::chrono::milliseconds(250);
constexpr double kStarvedTurnMs = 25.0;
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
  int width = 0, height = 0;  // of the frame under way
  // Render time the frame under way has had (passes and paused parts of passes): the scheduler
  // serves the frame that has had least first (least attained service), so a warm frame that
  // converges in a few short passes is not queued behind a cold one's long passes.
  double frame_ms = 0;
  Clock::time_point last_step = Clock::now();
};

// --- RenderService ---

RenderService::RenderService(Catalog& catalog, Metrics& metrics, RendererConfig cfg,
                             size_t max_http_queue)
    : catalog_(catalog), metrics_(metrics), cfg_(cfg), max_http_queue_(max_http_queue) {
  // The render thread never waits for one renderer's bricks: it passes over a renderer whose
  // bricks are loading (refine_ready) and serves the others meanwhile.
  cfg_.page_wait_ms = 0;
  // Host memory per session stays small beside the shared pool: a session's passes come often
  // enough to take its bricks in small batches.
  if (cfg_.page_ready_max == 0) cfg_.page_ready_max = 128;
  // One session's paging must not slow another's warm frames: loads take what raycasts leave.
  cfg_.pager_niceness = 19;
}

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
  metrics_.bricks_loaded += s.bricks_loaded;
  metrics_.bricks_evicted += s.bricks_evicted;
  if (s.yielded) return;  // counted when the pass is whole
  metrics_.passes++;
  metrics_.pass_seconds.observe(ms / 1000.0);
}

// Whether another session's frame should have the render thread before `j`'s, whose frame has
// had `attained` ms: one with a fresh update (a new frame, none yet), or a frame under way that
// can take a pass now and has had kOvertakeMs less.
bool RenderService::overtaken(const Stream& j, double attained) const {
  for (const auto& k : streams_) {
    if (k.get() == &j || k->closed) continue;
    SceneSlot::State st = k->slot->state();
    if (st.closed || !st.has_dataset) continue;
    double theirs = st.gen != k->cur.gen ? 0.0 : k->frame_ms;
    if (attained < theirs + kOvertakeMs) continue;
    if (st.gen != k->cur.gen) return true;
    if (k->frame_done || k->mode == Stream::Mode::Idle || !k->renderer) continue;
    if (k->renderer->refine_ready()) return true;
  }
  return false;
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
  if (j.mode != Stream::Mode::Still || j.frame_done) return false;
  if (j.passes == 0 || !j.renderer || j.renderer->refine_ready()) return true;
  *deadline = std::min(*deadline, now + kPagerPoll);
  return false;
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
  p.layers = false;  // a stream shows the colour only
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
  j.frame_ms = 0;
  j.width = p.width;
  j.height = p.height;
  j.renderer->begin_frame(s.camera, s.tf, p);
}

void RenderService::send(Stream& j, bool converged, const PassStats& ps, double pass_ms) {
  auto sink = j.slot->sink();
  if (!sink) return;
  bool moving = j.mode == Stream::Mode::Moving;
  bool png = converged && !moving && j.cur.options.still_png;
  int q = moving ? j.cur.options.quality_moving : j.cur.options.quality_still;
  FrameHeader h;
  h.input = j.cur.input;
  h.pass = uint16_t(std::min(j.passes, 65535));
  h.flags = uint16_t((converged && !moving ? kFlagConverged : 0) | (moving ? kFlagMoving : 0));
  h.codec = png ? Codec::Png : Codec::Jpeg;
  h.quality = uint8_t(png ? 0 : q);
  h.render_us = uint32_t(std::min(pass_ms * 1000.0, 4.0e9));
  auto f = std::make_shared<OutFrame>();
  f->gen = j.cur.gen;
  f->input = j.cur.input;
  f->converged = converged && !moving;
  f->change_time = j.cur.change_time;
  f->stats = {{"type", "stats"},
              {"input", j.cur.input},
              {"pass", j.passes},
              {"converged", f->converged},
              {"moving", moving},
              {"pass_ms", pass_ms},
              {"working_set_bricks", ps.working_set_bricks},
              {"working_set_bytes", ps.working_set_bytes},
              {"bricks_loaded", ps.bricks_loaded},
              {"skipped", j.skipped}};
  CacheStats c = j.renderer->source().cache_stats();
  f->stats["cache"] = {{"hits", c.hits}, {"misses", c.misses}, {"bytes", c.bytes}, {"capacity", c.capacity}};
  // A remote source's transport so far (the dataset's, shared by its sessions): as render --stats.
  if (c.fetch_requests)
    f->stats["transport"] = transport_json(c);
  j.skipped = 0;
  // Encoding runs on the encoder thread, so the next pass (another session's, or this one's
  // refinement) starts at once; the frame goes to it as 8-bit pixels (what the codecs take), a
  // quarter of the renderer's float image, which its next pass overwrites (read straight from
  // the renderer's output, so a session keeps no float copy of its frame).
  const float bg[3] = {0, 0, 0};
  auto rgb = std::make_shared<std::vector<uint8_t>>(j.renderer->rgb8(bg));
  int w = j.width, ht = j.height;
  std::weak_ptr<StreamSink> weak = sink;
  encoder_.post([this, rgb, w, ht, f, h, png, q, weak]() mutable {
    auto sink = weak.lock();
    if (!sink) return;
    try {
      std::vector<uint8_t> payload = png ? encode_png_rgb8(*rgb, w, ht) : encode_jpeg_rgb8(*rgb, w, ht, q);
      h.width = uint32_t(w);
      h.height = uint32_t(ht);
      h.server_time_us = unix_us();
      f->bytes = encode_frame(h, payload.data(), payload.size());
      f->stats["width"] = w;
      f->stats["height"] = ht;
      f->stats["frame_ms"] = ms_since(f->change_time);
      sink->deliver_frame(std::move(f));
    } catch (const std::exception& e) {
      metrics_.render_errors++;
      sink->deliver_error("render_failed", std::string("encoding failed: ") + e.what());
    }
  });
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
  const bool starved = t0 - j.last_step >= kStarved;
  try {
    // A still frame's pass stops part-way once a newer update has come (the next round starts
    // its frame), and pauses for another session's frame that has had less render time (unless
    // this is a starved session's turn); a moving frame's passes are short and always finish,
    // so motion is seen.
    Stream* jp = &j;
    if (j.mode == Stream::Mode::Still)
      j.renderer->set_control([this, jp, t0, starved] {
        if (jp->slot->state().gen != jp->cur.gen) return PassControl::Stop;
        double ran = ms_since(t0);
        if (starved && ran < kStarvedTurnMs) return PassControl::Go;
        return overtaken(*jp, jp->frame_ms + ran) ? PassControl::Yield : PassControl::Go;
      });
    else
      j.renderer->set_control({});
    converged = j.renderer->pass(&ps);
  } catch (const std::exception& e) {
    // A corrupt brick or a device failure fails this frame; the session waits for the next update.
    fail(j, "render_failed", "frame failed: " + catalog_.public_message(j.cur.dataset, e.what()));
    return;
  }
  double ms = ms_since(t0);
  account(ps, ms);
  j.frame_ms += ms;
  j.last_step = Clock::now();
  if (ps.yielded) return;  // taken up again when it is this session's turn
  if (ps.cancelled) {
    j.skipped++;
    metrics_.frames_skipped++;
    return;
  }
  j.working_set_bytes = ps.working_set_bytes;
  j.passes++;
  bool done = converged || j.passes >= j.limit;
  j.frame_done = done;
  bool stale = j.slot->state().gen != j.cur.gen;
  auto sink = j.slot->sink();
  // Skip a pass nobody will see: the client is behind, or a newer update already cancelled it.
  // A moving frame that a newer update overtook is still sent: it is the newest picture there is,
  // and encoding is off this thread.
  if (!done && (stale || (sink && sink->congested()))) {
    j.skipped++;
    metrics_.frames_skipped++;
    return;
  }
  send(j, converged || (done && j.mode == Stream::Mode::Still), ps, ms);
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
    if (h.stats.passes > 0 && !h.renderer->refine_ready()) return false;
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
    res.error = "render failed: " + catalog_.public_message(h.req.dataset, e.what());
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
        if (j->renderer) {
          j->renderer->set_control({});  // its hook reads the session
          release_http_renderer(j->renderer_dataset, std::move(j->renderer));
        }
      } else {
        (st.gen != j->cur.gen ? fresh : rest).push_back(j.get());
      }
    }
    streams_.erase(std::remove_if(streams_.begin(), streams_.end(), [](auto& j) { return j->closed; }),
                   streams_.end());
    bool http_waiting = !http_active_.empty() && std::none_of(http_active_.begin(), http_active_.end(), [](auto& h) {
      return !h->begun || !h->renderer || h->renderer->refine_ready();
    });
    if (fresh.empty() && rest.empty() && http_waiting) deadline = std::min(deadline, now + kPagerPoll);
    if (fresh.empty() && rest.empty() && (http_active_.empty() || http_waiting)) {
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

// One pass (or part of one) of the session that deserves it most: one that has waited
// kStarved, else a fresh update, else the frame that has had least render time (ties rotate).
// After as many session turns as there are ready sessions, a pass of each HTTP render.
void RenderService::run_round(std::vector<Stream*>& fresh, std::vector<Stream*>& rest, size_t* rr) {
  auto now = Clock::now();
  Stream* pick = nullptr;
  for (auto* j : fresh)
    if (now - j->last_step >= kStarved) pick = pick ? pick : j;
  for (auto* j : rest)
    if (!pick && now - j->last_step >= kStarved) pick = j;
  if (!pick && !fresh.empty()) pick = fresh[(*rr)++ % fresh.size()];
  if (!pick && !rest.empty()) {
    std::rotate(rest.begin(), rest.begin() + ((*rr)++ % rest.size()), rest.end());
    pick = *std::min_element(rest.begin(), rest.end(), [](auto* a, auto* b) { return a->frame_ms < b->frame_ms; });
  }
  if (pick) step(*pick);
  if (!pick || ++turns_since_http_ >= fresh.size() + rest.size()) {
    turns_since_http_ = 0;
    for (size_t i = 0; i < http_active_.size();) {
      if (step_http(*http_active_[i]))
        http_active_.erase(http_active_.begin() + i);
      else
        ++i;
    }
  }
  // Renderers share the device's pools: each pool is counted once.
  uint64_t ws = 0, n = 0;
  std::vector<FrameRenderer::PoolUse> pools;
  auto count_pool = [&](const FrameRenderer& r) {
    FrameRenderer::PoolUse u = r.pool_use();
    if (u.id && std::none_of(pools.begin(), pools.end(), [&](const auto& p) { return p.id == u.id; }))
      pools.push_back(u);
  };
  for (auto& j : streams_)
    if (j->renderer) {
      ws += j->working_set_bytes;
      n++;
      count_pool(*j->renderer);
    }
  for (auto& [ds, r] : http_idle_) count_pool(*r);
  for (auto& h : http_active_)
    if (h->renderer) count_pool(*h->renderer);
  n += http_idle_.size() + http_active_.size();
  uint64_t cap = 0, resident = 0;
  for (const auto& p : pools) {
    cap += p.capacity_bytes;
    resident += p.resident_bytes;
  }
  metrics_.working_set_bytes = ws;
  metrics_.renderers = n;
  metrics_.pool_bytes = cap;
  metrics_.pool_resident_bytes = resident;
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
  encoder_.drain();
  streams_.clear();
  http_idle_.clear();
}

}  // namespace gridleap::net
