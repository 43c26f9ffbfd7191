#pragma once
// The render thread: it owns every renderer (one per stream session, a few for HTTP renders)
// and runs passes for all of them in turns, one pass per session per round, sessions with a
// fresh update first, so one session's refinement never stalls another's interaction. The
// network side only hands over the newest scene of each session (a single slot, latest wins)
// and receives encoded frames; it never waits on a pass.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "core/camera.h"
#include "core/tf.h"
#include "image/encode.h"
#include "net/catalog.h"
#include "net/metrics.h"
#include "render/frame_renderer.h"

namespace gridleap::net {

using Clock = std::chrono::steady_clock;

struct StreamOptions {
  bool shading = false;
  int quality_moving = 60, quality_still = 90;
  bool still_png = true;      // converged stills as PNG (else JPEG at quality_still)
  double moving_scale = 0.5;  // resolution factor while moving
  int moving_passes = 1;      // passes of a moving frame
  int settle_ms = 120;        // quiet time before the still frame starts
  int max_passes = 1000;
  // A session's first frame on a dataset (its renderer cold: every brick missing) starts with a
  // pass at 1/preview of the width and height, whose requests page in the bricks for a fraction
  // of the rays; later frames, whose bricks are mostly resident, do not. 0 or 1: never.
  int preview = kColdPreview;
};

// An encoded frame on its way to a client.
struct OutFrame {
  std::vector<uint8_t> bytes;  // the frame message; seq is patched in when it is sent
  nlohmann::json stats;        // the stats message that follows it (seq filled in then too)
  uint64_t gen = 0;            // which scene update it shows
  uint32_t input = 0;
  bool converged = false;
  Clock::time_point change_time;  // when that update arrived
};

// The network end of a stream; called from the render thread.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  virtual void deliver_frame(std::shared_ptr<OutFrame> f) = 0;
  virtual void deliver_error(const std::string& code, const std::string& msg) = 0;
  // True while the client holds the maximum of unacknowledged frames: intermediate passes
  // are then not even encoded.
  virtual bool congested() const = 0;
};

// Wakes the render thread; shared so that a job outliving the service stays safe.
struct Wakeup {
  std::mutex mu;
  std::condition_variable cv;
  uint64_t events = 0;
  void notify() {
    {
      std::lock_guard lk(mu);
      events++;
    }
    cv.notify_all();
  }
};

class StreamJob {
 public:
  StreamJob(std::weak_ptr<StreamSink> sink, std::shared_ptr<Wakeup> wake, uint64_t id)
      : sink_(std::move(sink)), wake_(std::move(wake)), id_(id) {}
  // Network side. Each call replaces that part of the scene and cancels the frame under way.
  void set_dataset(const std::string& id, uint32_t input);
  void set_camera(const Camera& c, uint32_t input, bool moving);
  void set_tf(const TransferFunction& tf, uint32_t input, bool moving);
  void set_viewport(int w, int h, uint32_t input);
  void set_options(const StreamOptions& o, uint32_t input);
  StreamOptions options() const;
  bool has_dataset() const;
  void close();
  uint64_t id() const { return id_; }

 private:
  friend class RenderService;
  struct Scene {
    uint64_t gen = 0;
    std::string dataset;
    Camera camera = default_camera();
    TransferFunction tf = default_tf();
    int width = 512, height = 512;
    StreamOptions options;
    uint32_t input = 0;
    bool moving = false;
    Clock::time_point change_time = Clock::now();
  };
  void update(uint32_t input, bool moving, const std::function<void(Scene&)>& f);

  std::weak_ptr<StreamSink> sink_;
  std::shared_ptr<Wakeup> wake_;
  uint64_t id_;
  mutable std::mutex mu_;
  Scene want_;
  bool closed_ = false;

  // Render thread only.
  enum class Mode { Idle, Moving, Still };
  std::unique_ptr<FrameRenderer> renderer_;
  std::string renderer_dataset_;
  Scene cur_;
  Mode mode_ = Mode::Idle;
  bool cold_ = false;  // the renderer has begun no frame yet
  int passes_ = 0;
  int limit_ = 1;      // passes of the frame under way
  bool frame_done_ = true;
  uint64_t skipped_ = 0;
  uint64_t working_set_bytes_ = 0;
};

struct RenderRequest {
  std::string dataset;
  Camera camera = default_camera();
  TransferFunction tf = default_tf();
  FrameParams params;
  ImageFormat format = ImageFormat::Png;
  int quality = 90;
  float background[3] = {0, 0, 0};
};

struct RenderResult {
  int status = 200;  // 200, 400 (bad request), 404, 500 (render failed), 503 (shutting down)
  std::string error;
  std::vector<uint8_t> bytes;
  std::string content_type;
  FrameStats stats;
};

class RenderService {
 public:
  RenderService(Catalog& catalog, Metrics& metrics, RendererConfig cfg, size_t max_http_queue);
  ~RenderService();
  RenderService(const RenderService&) = delete;
  RenderService& operator=(const RenderService&) = delete;

  void start();
  // Finishes the pass under way, answers waiting HTTP renders with 503, drops every renderer.
  void stop();
  bool running() const;
  const RendererConfig& config() const { return cfg_; }

  std::shared_ptr<StreamJob> open_stream(std::weak_ptr<StreamSink> sink);
  // done runs on the render thread. False when the queue is full (the caller answers 503).
  bool submit(RenderRequest req, std::function<void(RenderResult)> done);

 private:
  struct HttpJob {
    RenderRequest req;
    std::function<void(RenderResult)> done;
    std::unique_ptr<FrameRenderer> renderer;
    FrameStats stats;
    bool begun = false;
    Clock::time_point t0 = Clock::now();
  };
  void loop();
  bool ready(StreamJob& j, Clock::time_point now, Clock::time_point* deadline);
  void step(StreamJob& j);
  bool step_http(HttpJob& h);  // true when finished
  void begin(StreamJob& j, bool moving);
  void send(StreamJob& j, bool converged, const PassStats& ps, double pass_ms);
  std::unique_ptr<FrameRenderer> http_renderer(const std::string& dataset);
  void release_http_renderer(const std::string& dataset, std::unique_ptr<FrameRenderer> r);
  void account(const PassStats& s, double ms);

  Catalog& catalog_;
  Metrics& metrics_;
  RendererConfig cfg_;
  size_t max_http_queue_;
  std::shared_ptr<Wakeup> wake_ = std::make_shared<Wakeup>();
  std::mutex mu_;  // guards jobs_, http_queue_, stop_
  std::vector<std::shared_ptr<StreamJob>> jobs_;
  std::deque<std::unique_ptr<HttpJob>> http_queue_;
  bool stop_ = false;
  bool running_ = false;
  uint64_t next_id_ = 1;
  std::thread thread_;
  // Render thread only.
  std::vector<std::unique_ptr<HttpJob>> http_active_;
  std::vector<std::pair<std::string, std::unique_ptr<FrameRenderer>>> http_idle_;
};

}  // namespace gridleap::net
