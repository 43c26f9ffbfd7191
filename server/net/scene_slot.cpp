#include "net/scene_slot.h"

namespace gridleap::net {

void SceneSlot::update(uint32_t input, bool moving, const std::function<void(StreamScene&)>& f) {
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

void SceneSlot::set_dataset(const std::string& id, uint32_t input) {
  update(input, false, [&](StreamScene& s) { s.dataset = id; });
}
void SceneSlot::set_camera(const Camera& c, uint32_t input, bool moving) {
  update(input, moving, [&](StreamScene& s) { s.camera = c; });
}
void SceneSlot::set_tf(const TransferFunction& tf, uint32_t input, bool moving) {
  update(input, moving, [&](StreamScene& s) { s.tf = tf; });
}
void SceneSlot::set_viewport(int w, int h, uint32_t input) {
  update(input, true, [&](StreamScene& s) {
    s.width = w;
    s.height = h;
  });
}
void SceneSlot::set_options(const StreamOptions& o, uint32_t input) {
  update(input, false, [&](StreamScene& s) { s.options = o; });
}

StreamOptions SceneSlot::options() const {
  std::lock_guard lk(mu_);
  return want_.options;
}

bool SceneSlot::has_dataset() const {
  std::lock_guard lk(mu_);
  return !want_.dataset.empty();
}

void SceneSlot::close() {
  {
    std::lock_guard lk(mu_);
    closed_ = true;
  }
  wake_->notify();
}

SceneSlot::State SceneSlot::state() const {
  std::lock_guard lk(mu_);
  return {want_.gen, closed_, !want_.dataset.empty()};
}

std::optional<StreamScene> SceneSlot::newer_than(uint64_t gen) const {
  std::lock_guard lk(mu_);
  if (want_.gen == gen) return std::nullopt;
  return want_;
}

}  // namespace gridleap::net
