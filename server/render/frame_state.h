#pragma once
// A session's frame on the device: the buffers its passes write and read (uniforms, the
// requests' hash table, counters, ray state, colour and layers, the two halves of the list of
// unfinished rays, the tiles' ranges and the first pass's tile list), what a pass leaves for the
// next (how many rays it left, in which half, the raster it ran at), and the read-back of the
// frame's image and layers from it. What depends on the pool or the TF (page table, slot use,
// cell bits, the baked TF) stays with the renderer.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <vector>

#include "core/image.h"
#include "gridleap_shared.h"
#include "render/vk_context.h"

namespace gridleap::vkr {

class FrameState {
 public:
  FrameState(const vk::Context& ctx, uint32_t hash_size);

  // Outputs for frames of w x h (with layers: a float4 per pixel more). Returns whether the
  // buffers were made anew (the descriptor set must then point at them); waits for the device
  // first. Throws UsageError when the rays do not fit the device's storage buffers.
  bool resize(int w, int h, bool layers);
  // The buffer of each binding this state holds (BIND_*), the others left as they are.
  void describe(VkDescriptorBufferInfo (&bi)[BINDING_COUNT]) const;

  // A frame of w x h begins (with layers or without): read-back is of its size, from a raster
  // of the same.
  void begin(int w, int h, bool layers);
  // A pass ran at rw x rh (a preview's raster is smaller than the frame).
  void set_raster(int rw, int rh);
  // A pass wrote the outputs: the read-back is to be made again.
  void mark_dirty() { image_dirty_ = layers_dirty_ = true; }

  void write_uniforms(const gpu::ModeFrame& mf);
  // Per RAY_TILE tile of the raster, tiles_x by tiles_y, the range of t where its rays may meet
  // something (two floats, empty when lo > hi); the tile list puts the tiles with a range first.
  void write_tiles(const std::vector<float>& ranges, int tiles_x, int tiles_y);
  uint32_t tiles_live() const { return tiles_live_; }
  uint32_t tiles_empty() const { return tiles_empty_; }

  // The unfinished rays: the last pass left `listed()` in one half of the ray list; a resuming
  // pass runs those and writes what it leaves to the other half.
  uint32_t listed() const { return listed_; }
  // FrameUniforms::list for a pass at raster width rw.
  gpu::uvec4 list_uniform(int rw) const;
  // After a pass that left `unfinished` rays: the next one reads the other half.
  void next_list(uint32_t unfinished) {
    listed_ = unfinished;
    list_half_ ^= 1u;
  }
  // A pass stopped part-way: no ray is left for the next (it starts afresh).
  void drop_list() { listed_ = 0; }

  // Clears the pass's hash table and counters (recorded in cb, before its dispatches).
  void record_clear(VkCommandBuffer cb) const;
  const gpu::Counters& counters() const { return *counters_.as<gpu::Counters>(); }
  const uint32_t* hash() const { return hash_.as<uint32_t>(); }

  // The frame's read-back: each pixel from the last raster's pixel whose footprint holds it.
  const ImageRGBA& image() const;
  std::vector<uint8_t> rgb8(const float background[3]) const;
  const std::vector<float>& depth_layer() const;
  const std::vector<float>& lod_layer() const;
  const std::vector<float>& class_layer() const;

 private:
  size_t raster_index(size_t i) const;
  void fill_layers() const;

  const vk::Context& ctx_;
  vk::Buffer uniforms_, hash_, counters_, rays_, color_, layers_, ray_list_;
  vk::Buffer tile_range_;  // per RAY_TILE tile of the raster, where its rays may meet anything (ray_bounds.h)
  vk::Buffer tile_list_;   // a first pass's tiles: those with a range, then the others
  uint32_t tiles_live_ = 0, tiles_empty_ = 0;  // counts of the two parts of tile_list_
  int out_w_ = 0, out_h_ = 0;  // the outputs' size
  int fw_ = 0, fh_ = 0;        // the frame's
  bool frame_layers_ = false;  // the frame has layers to read back
  int rw_ = 0, rh_ = 0;        // raster of the last pass: the frame's, or a preview's
  uint32_t listed_ = 0;        // rays the last pass left unfinished: the next resuming pass runs these
  uint32_t list_half_ = 0;     // which half of ray_list_ holds them

  mutable bool image_dirty_ = true, layers_dirty_ = true;
  mutable ImageRGBA image_;
  mutable std::vector<float> depth_, lod_, class_;
};

}  // namespace gridleap::vkr
