#pragma once
// What a stream session wants rendered, handed from the network side to the render thread: one
// slot holding the newest scene (latest wins), a generation that counts its changes, and a
// closed flag. The network side writes it; the render thread copies the scene out when the
// generation has moved on. It holds no render state.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "core/camera.h"
#include "core/tf.h"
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
  ModeParams modes;  // mode, iso, clip, crop, jitter, slice (render/render_params.h)
};

struct StreamScene {
  uint64_t gen = 0;  // counts the updates
  std::string dataset;
  Camera camera = default_camera();
  TransferFunction tf = default_tf();
  int width = 512, height = 512;
  StreamOptions options;
  uint32_t input = 0;  // the client's id of the newest update that carried one
  bool moving = false;
  Clock::time_point change_time = Clock::now();  // when the newest update arrived
};

class StreamSink;  // render_service.h

// Wakes the render thread; shared so that a slot outliving the service stays safe.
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

class SceneSlot {
 public:
  SceneSlot(std::weak_ptr<StreamSink> sink, std::shared_ptr<Wakeup> wake, uint64_t id)
      : sink_(std::move(sink)), wake_(std::move(wake)), id_(id) {}

  // Network side. Each call replaces that part of the scene (the render thread then cancels
  // the frame under way) and wakes the render thread.
  void set_dataset(const std::string& id, uint32_t input);
  void set_camera(const Camera& c, uint32_t input, bool moving);
  void set_tf(const TransferFunction& tf, uint32_t input, bool moving);
  void set_viewport(int w, int h, uint32_t input);
  void set_options(const StreamOptions& o, uint32_t input);
  StreamOptions options() const;
  bool has_dataset() const;
  void close();
  uint64_t id() const { return id_; }

  // Render thread side: one consistent look at the slot.
  struct State {
    uint64_t gen = 0;
    bool closed = false, has_dataset = false;
  };
  State state() const;
  // The scene, if its generation is not gen.
  std::optional<StreamScene> newer_than(uint64_t gen) const;
  std::shared_ptr<StreamSink> sink() const { return sink_.lock(); }

 private:
  void update(uint32_t input, bool moving, const std::function<void(StreamScene&)>& f);

  const std::weak_ptr<StreamSink> sink_;
  const std::shared_ptr<Wakeup> wake_;
  const uint64_t id_;
  mutable std::mutex mu_;
  StreamScene want_;
  bool closed_ = false;
};

}  // namespace gridleap::net
