#include "render/frame_state.h"

#include <cstring>
#include <string>

#include "core/error.h"
#include "render/vk_objects.h"

namespace gridleap::vkr {

namespace {
constexpr VkBufferUsageFlags kStorage =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
}  // namespace

FrameState::FrameState(const vk::Context& ctx, uint32_t hash_size) : ctx_(ctx) {
  uniforms_ = vk::Buffer(ctx_, sizeof(gpu::ModeFrame), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
  hash_ = vk::Buffer(ctx_, uint64_t(hash_size) * 8, kStorage, true);
  counters_ = vk::Buffer(ctx_, sizeof(gpu::Counters), kStorage, true);
}

bool FrameState::resize(int w, int h, bool layers) {
  uint64_t n = uint64_t(w) * uint64_t(h);
  // Frames without layers (a stream's) keep none: a float4 per pixel less for each session.
  VkDeviceSize layer_bytes = layers ? n * 16 : 16;
  if (w == out_w_ && h == out_h_ && layers_.size() == layer_bytes) return false;
  uint64_t ray_bytes = n * sizeof(gpu::RayState);
  if (ray_bytes > ctx_.props().limits.maxStorageBufferRange)
    throw UsageError("--size " + std::to_string(w) + "x" + std::to_string(h) +
                     ": too large for the device's storage buffers");
  vkDeviceWaitIdle(ctx_.device());
  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  rays_ = vk::Buffer(ctx_, ray_bytes, storage, false);
  color_ = vk::Buffer(ctx_, n * 16, storage, true);
  layers_ = vk::Buffer(ctx_, layer_bytes, storage, true);
  ray_list_ = vk::Buffer(ctx_, 2 * n * 4, storage, false);
  uint64_t tiles = uint64_t((w + gpu::RAY_TILE - 1) / gpu::RAY_TILE) *
                   uint64_t((h + gpu::RAY_TILE - 1) / gpu::RAY_TILE);
  tile_range_ = vk::Buffer(ctx_, tiles * 8, storage, true);
  tile_list_ = vk::Buffer(ctx_, tiles * 4, storage, true);
  out_w_ = w;
  out_h_ = h;
  return true;
}

void FrameState::describe(VkDescriptorBufferInfo (&bi)[BINDING_COUNT]) const {
  auto set_buf = [&](uint32_t b, const vk::Buffer& buf) { bi[b] = {buf.get(), 0, VK_WHOLE_SIZE}; };
  set_buf(BIND_FRAME, uniforms_);
  set_buf(BIND_HASH, hash_);
  set_buf(BIND_RAYS, rays_);
  set_buf(BIND_COLOR, color_);
  set_buf(BIND_LAYERS, layers_);
  set_buf(BIND_COUNTERS, counters_);
  set_buf(BIND_RAY_LIST, ray_list_);
  set_buf(BIND_TILE_RANGE, tile_range_);
  set_buf(BIND_TILE_LIST, tile_list_);
}

void FrameState::begin(int w, int h, bool layers) {
  fw_ = w;
  fh_ = h;
  frame_layers_ = layers;
  set_raster(w, h);
}

void FrameState::set_raster(int rw, int rh) {
  rw_ = rw;
  rh_ = rh;
  mark_dirty();
}

void FrameState::write_uniforms(const gpu::ModeFrame& mf) { std::memcpy(uniforms_.mapped(), &mf, sizeof(mf)); }

void FrameState::write_tiles(const std::vector<float>& r, int tiles_x, int tiles_y) {
  tiles_live_ = tiles_empty_ = 0;
  std::memcpy(tile_range_.mapped(), r.data(), r.size() * sizeof(float));
  // Tiles whose rays meet something first, the others after: each part gets its dispatch.
  uint32_t* list = tile_list_.as<uint32_t>();
  uint32_t n = 0;
  for (int part = 0; part < 2; ++part)
    for (int y = 0; y < tiles_y; ++y)
      for (int x = 0; x < tiles_x; ++x) {
        size_t i = size_t(y) * size_t(tiles_x) + size_t(x);
        bool live = r[2 * i] <= r[2 * i + 1];
        if (live == (part == 0)) list[n++] = uint32_t(x) | (uint32_t(y) << 16);
        if (part == 0 && live) ++tiles_live_;
      }
  tiles_empty_ = n - tiles_live_;
}

gpu::uvec4 FrameState::list_uniform(int rw) const {
  uint32_t half = uint32_t(out_w_) * uint32_t(out_h_);
  return {listed_, list_half_ * half, (list_half_ ^ 1u) * half,
          (uint32_t(rw) + gpu::RAY_TILE - 1) / gpu::RAY_TILE};
}

void FrameState::record_clear(VkCommandBuffer cb) const {
  vkCmdFillBuffer(cb, hash_.get(), 0, VK_WHOLE_SIZE, 0);
  vkCmdFillBuffer(cb, counters_.get(), 0, VK_WHOLE_SIZE, 0);
}

// Index into the last pass's raster of frame pixel i: the same pixel, or for a preview the
// one whose footprint holds it.
size_t FrameState::raster_index(size_t i) const {
  if (rw_ == fw_ && rh_ == fh_) return i;
  size_t x = (i % size_t(fw_)) * size_t(rw_) / size_t(fw_);
  size_t y = (i / size_t(fw_)) * size_t(rh_) / size_t(fh_);
  return y * size_t(rw_) + x;
}

const ImageRGBA& FrameState::image() const {
  if (image_dirty_) {
    if (image_.width != fw_ || image_.height != fh_) image_ = ImageRGBA(fw_, fh_);
    const float* c = color_.as<float>();
    if (rw_ == fw_ && rh_ == fh_) {
      std::memcpy(image_.rgba.data(), c, image_.rgba.size() * sizeof(float));
    } else {
      size_t n = size_t(fw_) * fh_;
      for (size_t i = 0; i < n; ++i) std::memcpy(&image_.rgba[4 * i], c + 4 * raster_index(i), 4 * sizeof(float));
    }
    image_dirty_ = false;
  }
  return image_;
}

std::vector<uint8_t> FrameState::rgb8(const float background[3]) const {
  size_t n = size_t(fw_) * fh_;
  std::vector<uint8_t> out(n * 3);
  const float* c = color_.as<float>();
  for (size_t i = 0; i < n; ++i) rgb8_pixel(c + 4 * raster_index(i), background, &out[3 * i]);
  return out;
}

void FrameState::fill_layers() const {
  GL_CHECK(frame_layers_);  // a frame begun without layers has none to give
  if (!layers_dirty_) return;
  size_t n = size_t(fw_) * fh_;
  depth_.resize(n);
  lod_.resize(n);
  class_.resize(n);
  const float* l = layers_.as<float>();
  for (size_t i = 0; i < n; ++i) {
    size_t j = raster_index(i);
    depth_[i] = l[4 * j];
    lod_[i] = l[4 * j + 1];
    class_[i] = l[4 * j + 2];
  }
  layers_dirty_ = false;
}

const std::vector<float>& FrameState::depth_layer() const {
  fill_layers();
  return depth_;
}
const std::vector<float>& FrameState::lod_layer() const {
  fill_layers();
  return lod_;
}
const std::vector<float>& FrameState::class_layer() const {
  fill_layers();
  return class_;
}

}  // namespace gridleap::vkr
