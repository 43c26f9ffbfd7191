#pragma once
// The raycast of a pass (rendering model section 7): its descriptor set, its dispatches over the
// tile list or the list of unfinished rays, cut into pieces where a control hook may stop or
// pause it between them, and a paused pass kept with the pool slots it pins until it goes on.
// The renderer drives it: it writes the frame's buffers (FrameState) and reads back the result.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "gridleap_shared.h"
#include "render/brick_pool.h"
#include "render/frame_renderer.h"
#include "render/frame_state.h"
#include "render/pipeline_library.h"
#include "render/vk_context.h"
#include "render/vk_objects.h"

namespace gridleap::vkr {

class RaycastPass {
 public:
  // A dispatch: (pipeline, first workgroup in its list, workgroups), or one 2D dispatch over
  // the raster (gy > 0: a first pass on a workgroup shape other than the tiles').
  struct Part {
    VkPipeline pipe;
    uint32_t base, groups, gy = 0;
  };
  // A pass's dispatches and what its tail needs; between its pieces, what is left of it.
  struct Job {
    std::vector<Part> parts;
    size_t next = 0;  // the first part not yet run
    uint32_t flags = 0;
    int rw = 0, rh = 0;
    bool preview = false;
    double raycast_ms = 0;  // of the pieces run so far
    double ms_per_group = 0;  // the last submission's time per workgroup (0: none yet)
  };

  // The pipelines of workgroups wg_x x wg_y over the pool layout (buffer_pool: the texel buffer
  // of corner records) for voxels of value_bytes, `levels` levels and bricks of edge `brick`.
  RaycastPass(vk::Context& ctx, bool buffer_pool, uint32_t wg_x, uint32_t wg_y, uint32_t value_bytes, uint32_t levels,
              uint32_t brick);

  // The pipeline of a frame-flag combination.
  vk::PipelineKey key(uint32_t flags) const;
  // Points the descriptor set at the buffers (one per binding, BIND_*) and the pool's storage.
  void bind(const VkDescriptorBufferInfo (&bi)[BINDING_COUNT], VkDescriptorImageInfo pool_image,
            VkBufferView pool_buffer, VkBufferView cells, VkBufferView pages);

  // The dispatches of a pass of these frame flags at rw x rh over fs's tile list or ray list;
  // pieces: the marching part cut in fine pieces (a control hook is set), which run() submits a
  // few milliseconds' worth at a time.
  std::vector<Part> parts(uint32_t flags, int rw, int rh, const FrameState& fs, bool pieces);
  // What a submission under a control hook aims to take: how long a pass makes another
  // session's frame (or its own next update) wait.
  static constexpr double kSubmissionMs = 4;
  // How many of parts, from parts[k], one submission under a control hook takes: the fine
  // pieces that continue parts[k]'s dispatch, as many as take at most a few milliseconds at
  // ms_per_group (the last submission's rate; 0: none yet, only parts[k]). At least one.
  static size_t submission_size(const std::vector<Part>& parts, size_t k, double ms_per_group);
  // One dispatch into cb.
  void record(VkCommandBuffer cb, const Part& part) const;
  // Runs job's parts from job.next (the first clears the pass's hash table and counters) until
  // the last, or until control (when set) says Stop or Yield between two submissions; moves
  // job.next on.
  PassControl run(Job& job, FrameState& fs, const std::function<PassControl()>& control);

  // A pass paused between its pieces: the next pass() goes on with it.
  bool paused() const { return paused_.has_value(); }
  // Keeps job until resume, and pins `slots` (those the page table maps) in lru meanwhile.
  // Under the pool's lock.
  void pause(Job job, BrickPool& lru, const std::vector<uint32_t>& slots);
  // The paused job, its slots unpinned. Under the pool's lock.
  Job resume(BrickPool& lru);
  // Drops a paused job, if any, unpinning its slots. Under the pool's lock.
  void drop(BrickPool& lru);

 private:
  void release(BrickPool& lru);

  vk::Context& ctx_;
  bool buffer_pool_;
  uint32_t wg_x_, wg_y_, value_bytes_, levels_, brick_;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;  // the library's, for this pool layout
  vk::UDescriptorPool dpool_;
  VkDescriptorSet dset_ = VK_NULL_HANDLE;
  std::optional<Job> paused_;
  std::vector<uint32_t> held_;  // slots pinned while it is paused
};

}  // namespace gridleap::vkr
