// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include "render/raycast_pass.h"

#include <algorithm>
#include <chrono>

#include "core/error.h"

namespace gridleap::vkr {

namespace {
// With a control hook the marching part is cut in fine pieces (at most kFine, of at least
// kMinGroups workgroups), and each submission takes as many consecutive ones as the rate of the
// last submission says fit in kPieceMs: a pass that a newer update made stale stops, and one
// that another session's frame should overtake pauses, within about that time however unevenly
// its rays cost. (Cut in equal numbers of workgroups, the pieces of a cold pass beside a warm
// session took 10 to 30 ms, which the warm session's next update waited for.)
constexpr uint32_t kFine = 512, kMinGroups = 4;
constexpr double kPieceMs = RaycastPass::kSubmissionMs;
}  // namespace

RaycastPass::RaycastPass(vk::Context& ctx, bool buffer_pool, uint32_t wg_x, uint32_t wg_y, uint32_t value_bytes,
                         uint32_t levels, uint32_t brick)
    : ctx_(ctx),
      buffer_pool_(buffer_pool),
      wg_x_(wg_x),
      wg_y_(wg_y),
      value_bytes_(value_bytes),
      levels_(levels),
      brick_(brick) {
  VkDevice dev = ctx_.device();
  layout_ = ctx_.pipelines().layout(buffer_pool_);
  VkDescriptorSetLayout dsl = ctx_.pipelines().set_layout(buffer_pool_);
  VkDescriptorPoolSize sizes[4] = {{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 2},
                                   {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1},
                                   {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, BINDING_COUNT},
                                   {VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER, 3}};
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.maxSets = 1;
  dpi.poolSizeCount = 4;
  dpi.pPoolSizes = sizes;
  VkDescriptorPool dp = VK_NULL_HANDLE;
  GL_VK(vkCreateDescriptorPool(dev, &dpi, nullptr, &dp));
  dpool_ = vk::UDescriptorPool(dev, dp);
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = dp;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &dsl;
  GL_VK(vkAllocateDescriptorSets(dev, &dai, &dset_));
}

vk::PipelineKey RaycastPass::key(uint32_t flags) const {
  return {buffer_pool_, {wg_x_, wg_y_, value_bytes_, flags, levels_, brick_}};
}

void RaycastPass::bind(const VkDescriptorBufferInfo (&bi)[BINDING_COUNT], VkDescriptorImageInfo pool_image,
                       VkBufferView pool_buffer, VkBufferView cells, VkBufferView pages) {
  std::vector<VkWriteDescriptorSet> writes;
  for (uint32_t b = 0; b < BINDING_COUNT; ++b) {
    if (b == (buffer_pool_ ? BIND_POOL : BIND_POOL_BUFFER)) continue;
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = dset_;
    w.dstBinding = b;
    w.descriptorCount = 1;
    w.descriptorType = vk::PipelineLibrary::binding_type(b);
    if (b == BIND_POOL) w.pImageInfo = &pool_image;
    else if (b == BIND_POOL_BUFFER) w.pTexelBufferView = &pool_buffer;
    else if (b == BIND_CELLS_TEX) w.pTexelBufferView = &cells;
    else if (b == BIND_PAGES_TEX) w.pTexelBufferView = &pages;
    else w.pBufferInfo = &bi[b];
    writes.push_back(w);
  }
  vkUpdateDescriptorSets(ctx_.device(), uint32_t(writes.size()), writes.data(), 0, nullptr);
}

std::vector<RaycastPass::Part> RaycastPass::parts(uint32_t flags, int rw, int rh, const FrameState& fs, bool pieces) {
  bool fresh = (flags & gpu::FRAME_FRESH) != 0;
  // FRAME_FINAL_ONLY only saves work, so until its variant is compiled (in the background) the
  // pass runs the usual one, which the renderer compiled ahead: the first image never waits
  // for a compilation it does not need.
  VkPipeline pipe = (flags & gpu::FRAME_FINAL_ONLY) ? ctx_.pipelines().get_if_ready(key(flags)) : VK_NULL_HANDLE;
  if (!pipe) pipe = ctx_.pipelines().get(key(flags & ~gpu::FRAME_FINAL_ONLY));
  uint32_t wg = wg_x_ * wg_y_;
  std::vector<Part> parts;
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
    const uint32_t n_live = fs.tiles_live(), n_empty = fs.tiles_empty();
    VkPipeline pipe_empty =
        n_empty > 0 ? ctx_.pipelines().get_if_ready(key((flags | gpu::FRAME_EMPTY) & ~gpu::FRAME_FINAL_ONLY)) : VK_NULL_HANDLE;
    uint32_t live = pipe_empty ? n_live : n_live + n_empty;
    if (live > 0) parts.push_back({pipe, 0, live});
    if (pipe_empty) parts.push_back({pipe_empty, n_live, n_empty});
  } else if (fs.listed() > 0) {
    parts.push_back({pipe, 0, (fs.listed() + wg - 1) / wg});
  }
  uint32_t cut = pieces && !parts.empty() ? std::min(kFine, parts[0].groups / kMinGroups) : 0;
  if (cut >= 2) {
    Part whole = parts[0];
    std::vector<Part> fine;
    uint32_t per = (whole.groups + cut - 1) / cut;
    for (uint32_t b = 0; b < whole.groups; b += per)
      fine.push_back({whole.pipe, whole.base + b, std::min(per, whole.groups - b)});
    fine.insert(fine.end(), parts.begin() + 1, parts.end());
    parts.swap(fine);
  }
  return parts;
}

void RaycastPass::record(VkCommandBuffer cb, const Part& part) const {
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, part.pipe);
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &dset_, 0, nullptr);
  gpu::RaycastPush push{part.base};
  vkCmdPushConstants(cb, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
  vkCmdDispatch(cb, part.groups, part.gy > 0 ? part.gy : 1, 1);
}

size_t RaycastPass::submission_size(const std::vector<Part>& parts, size_t k, double ms_per_group) {
  GL_CHECK(k < parts.size());
  const Part& first = parts[k];
  size_t n = 1;
  uint32_t groups = first.groups;
  // The fine pieces that follow are the same pipeline's next workgroups: one dispatch.
  while (k + n < parts.size() && ms_per_group > 0 && first.gy == 0) {
    const Part& p = parts[k + n];
    if (p.gy != 0 || p.pipe != first.pipe || p.base != first.base + groups ||
        double(groups + p.groups) * ms_per_group > kPieceMs)
      break;
    groups += p.groups;
    ++n;
  }
  return n;
}

PassControl RaycastPass::run(Job& job, FrameState& fs, const std::function<PassControl()>& control) {
  const std::vector<Part>& parts = job.parts;
  auto begin_pass = [&](VkCommandBuffer cb) {
    fs.record_clear(cb);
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
  if (!control) {
    ctx_.run_once([&](VkCommandBuffer cb) {
      begin_pass(cb);
      for (size_t k = job.next; k < parts.size(); ++k) record(cb, parts[k]);
      end_pass(cb);
    });
    job.next = parts.size();
    return PassControl::Go;
  }
  for (size_t ran = 0; job.next < parts.size(); ++ran) {
    // Asked between submissions only: each call runs at least one, so a paused pass always moves on.
    if (ran > 0) {
      PassControl c = control();
      if (c != PassControl::Go) return c;
    }
    const size_t k = job.next;
    const size_t n = submission_size(parts, k, job.ms_per_group);
    Part sub = parts[k];
    for (size_t i = 1; i < n; ++i) sub.groups += parts[k + i].groups;
    auto t0 = std::chrono::steady_clock::now();
    ctx_.run_once([&](VkCommandBuffer cb) {
      if (k == 0) begin_pass(cb);
      else  // the pieces share the pass's counters, hash table and ray list
        vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                           VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
      record(cb, sub);
      if (k + n == parts.size()) end_pass(cb);
    });
    // Its time with the submission's own cost: the next one is sized to take kPieceMs whole.
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    job.ms_per_group = std::max(ms, 1e-3) / double(std::max(sub.groups * std::max(sub.gy, 1u), 1u));
    job.next = k + n;
  }
  return PassControl::Go;
}

void RaycastPass::pause(Job job, BrickPool& lru, const std::vector<uint32_t>& slots) {
  GL_CHECK(!paused_);
  for (uint32_t s : slots) {
    lru.pin(s);
    held_.push_back(s);
  }
  paused_ = std::move(job);
}

RaycastPass::Job RaycastPass::resume(BrickPool& lru) {
  GL_CHECK(paused_);
  Job job = std::move(*paused_);
  paused_.reset();
  release(lru);
  return job;
}

void RaycastPass::drop(BrickPool& lru) {
  paused_.reset();
  release(lru);
}

void RaycastPass::release(BrickPool& lru) {
  for (uint32_t s : held_) lru.unpin(s);
  held_.clear();
}

}  // namespace gridleap::vkr
