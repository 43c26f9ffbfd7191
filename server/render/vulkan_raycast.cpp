// The Vulkan renderer's side of a pass's raycast (RaycastPass runs its dispatches): a paused pass
// taken up again, and what becomes of a pass stopped, paused or whole (rendering model section 7's
// passes).
#include "render/vulkan_renderer.h"

#include "render/vulkan_renderer_impl.h"

namespace gridleap::vkr {

bool VulkanRenderer::resume_pass(PassStats* stats) {
  auto t_total = Clock::now();
  pass_cpu0_ = process_cpu_ms();
  PassStats ps;
  auto pool_lock = pool_->lock();
  RaycastPass::Job pp = pass_->resume(pool_->slots_lru());
  // While it was paused other renderers may have loaded bricks of this source that its page
  // table lacks (and, were a slot not held, evicted it): the pieces still to come sample what
  // the pool holds now. Every ray is in one piece.
  sync_pool();
  auto t_ray = Clock::now();
  PassControl c = pass_->run(pp, *fs_, control_);
  ps.raycast_ms = ms_since(t_ray);
  return end_raycast(c, std::move(pp), ps, t_total, stats);
}

bool VulkanRenderer::end_raycast(PassControl c, RaycastPass::Job pp, PassStats& ps, Clock::time_point t_total,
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
    ps.yielded = true;
    pass_->pause(std::move(pp), pool_->slots_lru(), pt_.mapped_slots());
  }
  if (c != PassControl::Go) {
    ps.total_ms = ms_since(t_total);
    ps.cpu_ms = process_cpu_ms() - pass_cpu0_;
    if (stats) *stats = ps;
    return false;
  }
  ps.raycast_ms = pp.raycast_ms;
  return finish_pass(pp, ps, t_total, stats);
}

}  // namespace gridleap::vkr
