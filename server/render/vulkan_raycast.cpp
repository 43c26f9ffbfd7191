// The raycast of a pass: its dispatches, cut into pieces where a control hook may stop or pause
// it between them, and a paused pass taken up again (rendering model section 7's passes).
#include "render/vulkan_renderer.h"

#include "render/vulkan_renderer_impl.h"

namespace gridleap::vkr {

namespace {
// With a control hook the marching part is cut in pieces, each its own submission: a pass that
// a newer update made stale stops, and one that another session's frame should overtake
// pauses, within a piece's time: at least 16 pieces, more where the last raycast took longer
// than 16 x kPieceMs (a cold pass of a large source beside a session that interacts).
constexpr uint32_t kPieces = 16, kMaxPieces = 128;
constexpr double kPieceMs = 8;
}  // namespace

std::vector<VulkanRenderer::RaycastPart> VulkanRenderer::raycast_parts(uint32_t flags, int rw, int rh) {
  bool fresh = (flags & gpu::FRAME_FRESH) != 0;
  VkPipeline pipe = ctx_.pipelines().get(pipeline_key(flags));
  uint32_t wg = wg_x_ * wg_y_;
  std::vector<RaycastPart> parts;
  // A first pass runs its tiles from tile_list: those whose rays meet something with the
  // march, the others with a variant that has none (until that variant is compiled, the march
  // takes them too: their rays stop at once).
  bool by_tiles = fresh && wg_x_ == gpu::RAY_TILE && wg_y_ == gpu::RAY_TILE;
  if (fresh && !by_tiles) {
    // A first pass on another workgroup shape: one 2D dispatch over the raster.
    parts.push_back({pipe, 0, (uint32_t(rw) + wg_x_ - 1) / wg_x_, (uint32_t(rh) + wg_y_ - 1) / wg_y_});
    return parts;
  }
  if (by_tiles) {
    const uint32_t n_live = fs_->tiles_live(), n_empty = fs_->tiles_empty();
    VkPipeline pipe_empty =
        n_empty > 0 ? ctx_.pipelines().get_if_ready(pipeline_key(flags | gpu::FRAME_EMPTY)) : VK_NULL_HANDLE;
    uint32_t live = pipe_empty ? n_live : n_live + n_empty;
    if (live > 0) parts.push_back({pipe, 0, live});
    if (pipe_empty) parts.push_back({pipe_empty, n_live, n_empty});
  } else if (fs_->listed() > 0) {
    parts.push_back({pipe, 0, (fs_->listed() + wg - 1) / wg});
  }
  const uint32_t pieces = std::clamp(uint32_t(last_raycast_ms_ / kPieceMs), kPieces, kMaxPieces);
  if (control_ && !parts.empty() && parts[0].groups >= 2 * pieces) {
    RaycastPart whole = parts[0];
    std::vector<RaycastPart> cut;
    uint32_t per = (whole.groups + pieces - 1) / pieces;
    for (uint32_t b = 0; b < whole.groups; b += per)
      cut.push_back({whole.pipe, whole.base + b, std::min(per, whole.groups - b)});
    cut.insert(cut.end(), parts.begin() + 1, parts.end());
    parts.swap(cut);
  }
  return parts;
}

PassControl VulkanRenderer::run_parts(const std::vector<RaycastPart>& parts, size_t* next) {
  auto dispatch = [&](VkCommandBuffer cb, const RaycastPart& part) {
    vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, part.pipe);
    vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, playout_, 0, 1, &dset_, 0, nullptr);
    gpu::RaycastPush push{part.base};
    vkCmdPushConstants(cb, playout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
    vkCmdDispatch(cb, part.groups, part.gy > 0 ? part.gy : 1, 1);
  };
  auto begin_pass = [&](VkCommandBuffer cb) {
    fs_->record_clear(cb);
    vk::memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                       VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_UNIFORM_READ_BIT);
  };
  auto end_pass = [&](VkCommandBuffer cb) {
    vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                       VK_ACCESS_HOST_READ_BIT);
  };
  if (parts.empty()) {  // nothing to march: the pass still clears its counters and hash table
    ctx_.run_once([&](VkCommandBuffer cb) {
      begin_pass(cb);
      end_pass(cb);
    });
    return PassControl::Go;
  }
  if (!control_) {
    ctx_.run_once([&](VkCommandBuffer cb) {
      begin_pass(cb);
      for (size_t k = *next; k < parts.size(); ++k) dispatch(cb, parts[k]);
      end_pass(cb);
    });
    *next = parts.size();
    return PassControl::Go;
  }
  for (size_t ran = 0; *next < parts.size(); ++ran) {
    // Asked between pieces only: each call runs at least one, so a paused pass always moves on.
    if (ran > 0) {
      PassControl c = control_();
      if (c != PassControl::Go) return c;
    }
    size_t k = *next;
    ctx_.run_once([&](VkCommandBuffer cb) {
      if (k == 0) begin_pass(cb);
      else  // the pieces share the pass's counters, hash table and ray list
        vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                           VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
      dispatch(cb, parts[k]);
      if (k + 1 == parts.size()) end_pass(cb);
    });
    *next = k + 1;
  }
  return PassControl::Go;
}

bool VulkanRenderer::resume_pass(PassStats* stats) {
  auto t_total = Clock::now();
  PassStats ps;
  PausedPass pp = std::move(*paused_);
  paused_.reset();
  auto pool_lock = pool_->lock();
  release_held();
  // While it was paused other renderers may have loaded bricks of this source that its page
  // table lacks (and, were a slot not held, evicted it): the pieces still to come sample what
  // the pool holds now. Every ray is in one piece.
  sync_pool();
  auto t_ray = Clock::now();
  PassControl c = run_parts(pp.parts, &pp.next);
  ps.raycast_ms = ms_since(t_ray);
  return end_raycast(c, std::move(pp), ps, t_total, stats);
}

bool VulkanRenderer::end_raycast(PassControl c, PausedPass pp, PassStats& ps, Clock::time_point t_total,
                                 PassStats* stats) {
  pp.raycast_ms += ps.raycast_ms;
  if (c == PassControl::Stop) {
    // Stopped part-way: the rays' state is partly this pass's, so the next pass starts afresh.
    ps.cancelled = true;
    reset_rays_ = true;
    first_pass_ = true;
    fs_->drop_list();
    fs_->mark_dirty();
  } else if (c == PassControl::Yield) {
    // A paused pass is still in flight: the slots its page table maps stay until it goes on,
    // so another session's loads neither take them nor, in a small pool, keep it from ever
    // finishing: eviction never takes a brick that a pass in flight samples.
    for (uint32_t s : pt_.mapped_slots()) {
      pool_->slots_lru().pin(s);
      held_.push_back(s);
    }
    ps.yielded = true;
    paused_ = std::move(pp);
  }
  if (c != PassControl::Go) {
    ps.total_ms = ms_since(t_total);
    if (stats) *stats = ps;
    return false;
  }
  ps.raycast_ms = pp.raycast_ms;
  return finish_pass(pp, ps, t_total, stats);
}

void VulkanRenderer::release_held() {
  for (uint32_t s : held_) pool_->slots_lru().unpin(s);
  held_.clear();
}

}  // namespace gridleap::vkr
