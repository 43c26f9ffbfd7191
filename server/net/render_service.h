#pragma once
// The render thread: it owns every renderer (one per stream session, a few for HTTP renders)
// and runs passes for all of them in turns: the session whose frame has had least render time
// first (a fresh update's frame has had none), a long pass paused between its pieces when
// another session's frame overtakes it, so one session's refinement or paging never stalls
// another's interaction. The
// network side only hands over the newest scene of each session (a SceneSlot, latest wins)
// and receives encoded frames; it never waits on a pass.
#include <chrono>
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
#include "core/serial_worker.h"
#include "core/tf.h"
#include "image/encode.h"
#include "net/catalog.h"
#include "net/metrics.h"
#include "net/scene_slot.h"
#include "render/frame_renderer.h"

namespace gridleap::net {

// An encoded frame on its way to a client.
struct OutFrame {
  std::vector<uint8_t> bytes;  // the frame message; seq is patched in when it is sent
  nlohmann::json stats;        // the stats message that follows it (seq filled in then too)
  uint64_t gen = 0;            // which scene update it shows
  uint32_t input = 0;
  bool converged = false;
  Clock::time_point change_time;  // when that update arrived
};

// The network end of a stream; called from the render thread and the encoder thread.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  virtual void deliver_frame(std::shared_ptr<OutFrame> f) = 0;
  virtual void deliver_error(const std::string& code, const std::string& msg) = 0;
  // True while the client holds the maximum of unacknowledged frames: intermediate passes
  // are then not even encoded.
  virtual bool congested() const = 0;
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

  // A new stream session's slot; the render thread picks it up on its next round.
  std::shared_ptr<SceneSlot> open_stream(std::weak_ptr<StreamSink> sink);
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
  struct Stream;  // a session's render state, render thread only
  void loop();
  void run_round(std::vector<Stream*>& fresh, std::vector<Stream*>& rest, size_t* rr);
  void drain();
  bool ready(Stream& j, const SceneSlot::State& st, Clock::time_point now, Clock::time_point* deadline);
  void step(Stream& j);
  bool start_frame(Stream& j, bool fresh);  // false when it failed (the session was told)
  void fail(Stream& j, const char* code, const std::string& msg);
  bool step_http(HttpJob& h);  // true when finished
  void begin(Stream& j, bool moving);
  void send(Stream& j, bool converged, const PassStats& ps, double pass_ms);
  std::unique_ptr<FrameRenderer> http_renderer(const std::string& dataset);
  void release_http_renderer(const std::string& dataset, std::unique_ptr<FrameRenderer> r);
  void account(const PassStats& s, double ms);
  bool overtaken(const Stream& j, double attained) const;

  Catalog& catalog_;
  Metrics& metrics_;
  RendererConfig cfg_;
  size_t max_http_queue_;
  std::shared_ptr<Wakeup> wake_ = std::make_shared<Wakeup>();
  std::mutex mu_;  // guards opened_, http_queue_, stop_
  std::vector<std::shared_ptr<SceneSlot>> opened_;  // slots the render thread has not taken yet
  std::deque<std::unique_ptr<HttpJob>> http_queue_;
  bool stop_ = false;
  bool running_ = false;
  uint64_t next_id_ = 1;
  std::thread thread_;
  // Render thread only.
  std::vector<std::unique_ptr<Stream>> streams_;
  std::vector<std::unique_ptr<HttpJob>> http_active_;
  std::vector<std::pair<std::string, std::unique_ptr<FrameRenderer>>> http_idle_;
  size_t turns_since_http_ = 0;
  // Encodes stream frames off the render thread, in the order they were rendered. Declared
  // last: destroyed first, after its last frames went out.
  SerialWorker encoder_{4};
};

}  // namespace gridleap::net
