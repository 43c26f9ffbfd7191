#include "render/device_pool.h"

// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "core/error.h"
#include "gridleap_shared.h"

namespace gridleap {
namespace {

VkFormat record_format(size_t value_bytes) {
  return value_bytes == 1 ? VK_FORMAT_R32_UINT : value_bytes == 2 ? VK_FORMAT_R32G32_UINT : VK_FORMAT_R32G32B32A32_UINT;
}

uint64_t slot_voxels(int brick) {
  uint64_t S = uint64_t(brick) + 2 * gpu::GHOST;
  return S * S * S;
}

// Whether a texel-buffer pool of the budget fits the device (its texel limit, the record format).
bool buffer_fits(const vk::Context& ctx, const DevicePoolSpec& s) {
  VkFormatProperties rfp;
  vkGetPhysicalDeviceFormatProperties(ctx.physical(), record_format(s.value_bytes), &rfp);
  uint64_t slot_bytes = 4 * slot_voxels(s.brick) * s.value_bytes;
  uint64_t slots = std::max<uint64_t>(1, (s.budget_mb << 20) / slot_bytes);
  return slots * slot_voxels(s.brick) <= ctx.props().limits.maxTexelBufferElements &&
         (rfp.bufferFeatures & VK_FORMAT_FEATURE_STORAGE_TEXEL_BUFFER_BIT) != 0;
}

// A layout transition of the whole atlas between the given stages and accesses.
void atlas_barrier(VkCommandBuffer cb, VkImage image, VkImageLayout from, VkImageLayout to,
                   VkPipelineStageFlags src_stage, VkAccessFlags src_access, VkPipelineStageFlags dst_stage,
                   VkAccessFlags dst_access) {
  VkImageMemoryBarrier ib{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  ib.oldLayout = from;
  ib.newLayout = to;
  ib.srcQueueFamilyIndex = ib.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  ib.image = image;
  ib.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  ib.srcAccessMask = src_access;
  ib.dstAccessMask = dst_access;
  vkCmdPipelineBarrier(cb, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &ib);
}

// The process's pools, held weakly: a pool lives while a renderer uses it.
struct PoolRegistry {
  std::mutex mu;
  std::map<std::pair<const vk::Context*, DevicePoolSpec>, std::weak_ptr<DevicePool>> pools;
};
PoolRegistry g_pools;

}  // namespace

PoolLayout DevicePool::resolve_layout(const vk::Context& ctx, const DevicePoolSpec& spec) {
  // CPU drivers filter textures in software, several times slower than reading a buffer
  // (`git show c7eea3b:docs/bench/render.md`): there the pool is a storage texel buffer when it fits the device's
  // texel limit (128 M texels on lavapipe: 512 MiB of uint8 records, against 128 MiB for a storage
  // buffer, and as fast). Its slots hold 2x2-corner records, so a budget holds 4x fewer bricks.
  bool fits = buffer_fits(ctx, spec);
  PoolLayout layout = spec.layout;
  if (layout == PoolLayout::Auto)
    layout = ctx.props().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU && fits ? PoolLayout::TexelBuffer : PoolLayout::Atlas;
  if (layout == PoolLayout::TexelBuffer && !fits)
    throw UsageError("pool_layout buffer: pool_mb " + std::to_string(spec.budget_mb) +
                     " exceeds the device's texel buffer limit (" +
                     std::to_string(ctx.props().limits.maxTexelBufferElements) + " texels)");
  return layout;
}

std::shared_ptr<DevicePool> DevicePool::shared(const std::shared_ptr<vk::Context>& ctx, DevicePoolSpec spec) {
  spec.layout = resolve_layout(*ctx, spec);
  std::lock_guard<std::mutex> lk(g_pools.mu);
  auto& w = g_pools.pools[{ctx.get(), spec}];
  if (auto p = w.lock()) return p;
  auto p = std::make_shared<DevicePool>(ctx, spec);
  w = p;
  return p;
}

DevicePool::DevicePool(std::shared_ptr<vk::Context> ctxp, const DevicePoolSpec& spec) : ctx_(std::move(ctxp)) {
  vk::Context& ctx = *ctx_;
  GL_CHECK(spec.layout != PoolLayout::Auto);
  buffer_ = spec.layout == PoolLayout::TexelBuffer;
  S_ = spec.brick + 2 * int(gpu::GHOST);
  data_slot_bytes_ = slot_voxels(spec.brick) * spec.value_bytes;
  dev_slot_bytes_ = buffer_ ? 4 * data_slot_bytes_ : data_slot_bytes_;
  if (!buffer_) {
    VkFormatProperties fp;
    vkGetPhysicalDeviceFormatProperties(ctx.physical(), spec.format, &fp);
    VkFormatFeatureFlags need = VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT |
                                VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT | VK_FORMAT_FEATURE_TRANSFER_DST_BIT;
    if ((fp.optimalTilingFeatures & need) != need)
      throw Error(std::string("vulkan: device ") + ctx.choice().name + " cannot filter " +
                  std::to_string(spec.value_bytes) + "-byte values in 3D images linearly");
  }
  const auto& lim = ctx.props().limits;
  uint64_t want = std::max<uint64_t>(1, (spec.budget_mb << 20) / dev_slot_bytes_);
  uint32_t max_per_axis = lim.maxImageDimension3D / uint32_t(S_);
  if (max_per_axis == 0) throw Error("vulkan: 3D images too small for bricks of " + std::to_string(spec.brick));
  uint64_t n = 0;
  if (buffer_) {
    // Slot s is at texel s * S^3: only the count matters (the uniforms still name a grid).
    px_ = std::min<uint32_t>(max_per_axis, uint32_t(std::ceil(std::cbrt(double(want)))));
    py_ = std::min<uint32_t>(max_per_axis, uint32_t((want + px_ - 1) / px_));
    py_ = std::min(py_, px_);
    pz_ = std::min<uint32_t>(max_per_axis, uint32_t((want + uint64_t(px_) * py_ - 1) / (uint64_t(px_) * py_)));
    n = std::min<uint64_t>(want, uint64_t(px_) * py_ * pz_);
  } else {
    // The atlas's extents are powers of two, so that a normalised coordinate (texel / extent) is
    // exact and, with the shader's positions snapped to 1/256 texel, a sample reads the same
    // value whichever slot its brick is in (a converged frame does not depend on the pool's
    // history). The largest such atlas within the budget, as cubic as possible.
    uint64_t texels = std::max<uint64_t>(1, (spec.budget_mb << 20) / spec.value_bytes);
    uint32_t max_d = 1;
    while (max_d * 2 <= lim.maxImageDimension3D) max_d *= 2;
    uint32_t min_d = 1;
    while (min_d < uint32_t(S_)) min_d *= 2;
    std::array<uint32_t, 3> d{min_d, min_d, min_d};
    for (bool grew = true; grew;) {
      grew = false;
      int a = d[0] <= d[1] && d[0] <= d[2] ? 0 : d[1] <= d[2] ? 1 : 2;
      for (int t = 0; t < 3 && !grew; ++t, a = (a + 1) % 3)
        if (d[a] < max_d && uint64_t(d[0]) * d[1] * d[2] * 2 <= texels) {
          d[a] *= 2;
          grew = true;
        }
    }
    extent_ = d;
    px_ = d[0] / uint32_t(S_);
    py_ = d[1] / uint32_t(S_);
    pz_ = d[2] / uint32_t(S_);
    n = uint64_t(px_) * py_ * pz_;
  }

  if (buffer_) {
    pool_buf_ = vk::Buffer(ctx, n * dev_slot_bytes_,
                           VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, false);
    VkBufferViewCreateInfo bvi{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
    bvi.buffer = pool_buf_.get();
    bvi.format = record_format(spec.value_bytes);
    bvi.range = VK_WHOLE_SIZE;
    VkBufferView bv = VK_NULL_HANDLE;
    GL_VK(vkCreateBufferView(ctx.device(), &bvi, nullptr, &bv));
    pool_view_ = vk::UBufferView(ctx.device(), bv);
  } else {
    atlas_ = vk::Image3D(ctx, spec.format, extent_[0], extent_[1], extent_[2]);
  }
  VkSamplerCreateInfo sci{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
  sci.magFilter = VK_FILTER_LINEAR;
  sci.minFilter = VK_FILTER_LINEAR;
  sci.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
  sci.addressModeU = sci.addressModeV = sci.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
  sci.maxLod = 0;
  VkSampler smp = VK_NULL_HANDLE;
  GL_VK(vkCreateSampler(ctx.device(), &sci, nullptr, &smp));
  sampler_ = vk::USampler(ctx.device(), smp);

  slots_ = BrickPool(uint32_t(n));
  range_.assign(n, {0, 0});
  GL_CHECK(spec.brick % int(gpu::CELL) == 0);
  int cb = spec.brick / int(gpu::CELL);
  ncells_ = size_t(cb) * cb * cb;
  cell_q_.assign(n * ncells_ * kCellRangeValues, 0);
  gen_.assign(n, 0);
  size_t staging_bytes = std::min<size_t>(size_t(64) << 20, std::max<size_t>(dev_slot_bytes_, spec.budget_mb << 20));
  size_t staging_slots = std::max<size_t>(1, staging_bytes / dev_slot_bytes_);
  staging_ = vk::Buffer(ctx, staging_slots * dev_slot_bytes_, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true);
  // A quarter is kept for bricks that loaded without a slot, so that their upload finds one.
  staging_free_ = std::make_unique<StagingSlots>(staging_slots, std::max<size_t>(1, staging_slots / 4));

  // The pool is cleared, and so committed, at creation: its memory is the budget whatever the
  // data (on a GPU it is device memory from the start; on a CPU driver an untouched allocation
  // would otherwise grow with the working set). The atlas then starts readable by shaders;
  // uploads move it in and out of transfer layout.
  ctx.run_once([&](VkCommandBuffer cb) {
    if (buffer_) {
      vkCmdFillBuffer(cb, pool_buf_.get(), 0, VK_WHOLE_SIZE, 0);
      vk::memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                         VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                         VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_READ_BIT);
      return;
    }
    atlas_barrier(cb, atlas_.get(), VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                  VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, 0, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT);
    VkClearColorValue zero{};
    VkImageSubresourceRange all{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vkCmdClearColorImage(cb, atlas_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &zero, 1, &all);
    atlas_barrier(cb, atlas_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                  VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                  VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                  VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT);
  });
}

std::array<float, 3> DevicePool::atlas_inv() const {
  return {1.0f / float(extent_[0]), 1.0f / float(extent_[1]), 1.0f / float(extent_[2])};
}

uint32_t DevicePool::source_id(const std::shared_ptr<BrickSource>& src) {
  for (uint32_t i = 0; i < sources_.size(); ++i)
    if (auto s = sources_[i].lock(); s && s == src) return i;
  // A source no one holds any more leaves slots nobody maps: they go first when space is needed.
  for (uint32_t i = 0; i < sources_.size(); ++i)
    if (sources_[i].expired()) {
      for (uint32_t s = 0; s < slots(); ++s)
        if (slots_.brick_of(s) != BrickPool::kNoKey && BrickPool::source_of(slots_.brick_of(s)) == i) {
          where_.erase(slots_.brick_of(s));
          slots_.release(s);
          gen_[s] = next_gen_++;
        }
      resident_.store(slots_.used(), std::memory_order_relaxed);
      sources_[i] = src;
      learned_[i].clear();
      return i;
    }
  sources_.push_back(src);
  learned_.emplace_back();
  return uint32_t(sources_.size() - 1);
}

uint32_t DevicePool::find(uint64_t key) const {
  auto it = where_.find(key);
  return it == where_.end() ? BrickPool::kNone : it->second;
}

uint32_t DevicePool::allocate(uint64_t key, uint64_t* evicted) {
  uint32_t s = slots_.allocate(key, evicted);
  if (s == BrickPool::kNone) return s;
  if (*evicted != BrickPool::kNoKey) where_.erase(*evicted);
  where_[key] = s;
  gen_[s] = next_gen_++;
  resident_.store(slots_.used(), std::memory_order_relaxed);
  return s;
}

void DevicePool::set_contents(uint32_t slot, std::array<float, 2> range, const uint16_t* cells_q) {
  range_[slot] = range;
  std::copy_n(cells_q, ncells_ * kCellRangeValues, cell_q_.data() + size_t(slot) * ncells_ * kCellRangeValues);
  gen_[slot] = next_gen_++;
}

uint32_t DevicePool::next_pass_mark() { return ++pass_mark_; }

void DevicePool::set_claims(uint32_t claimant, const std::vector<uint64_t>& keys) {
  auto& mine = claimed_[claimant];
  for (uint64_t k : mine)
    if (auto it = claims_.find(k); it != claims_.end() && it->second == claimant) claims_.erase(it);
  mine.clear();
  for (uint64_t k : keys)
    if (claims_.emplace(k, claimant).second) mine.push_back(k);
  if (mine.empty()) claimed_.erase(claimant);
}

bool DevicePool::claimed_by_other(uint32_t claimant, uint64_t key) const {
  auto it = claims_.find(key);
  return it != claims_.end() && it->second != claimant;
}

namespace {
// A leased staging slot: its memory until upload() takes it; destroyed unused, free again.
class StagingLease final : public BrickBytes {
 public:
  StagingLease(std::shared_ptr<DevicePool> pool, StagingSlots* free, uint8_t* at, size_t slot)
      : pool_(std::move(pool)), free_(free), at_(at), slot_(slot) {}
  ~StagingLease() override {
    if (free_) free_->give_back(slot_);
  }
  uint8_t* bytes() override { return at_; }
  // The slot, no longer given back here: the upload frees it by its fence.
  size_t hand_over() {
    free_ = nullptr;
    return slot_;
  }

 private:
  std::shared_ptr<DevicePool> pool_;  // the staging memory lives as long as a lease does
  StagingSlots* free_;
  uint8_t* at_;
  size_t slot_;
};
}  // namespace

std::unique_ptr<BrickBytes> DevicePool::lease_staging(bool from_reserve) {
  std::optional<size_t> s = staging_free_->take(from_reserve);
  if (!s && from_reserve) {  // a render thread: it may ask the device (loaders never take its lock)
    reclaim_staging();
    s = staging_free_->take(from_reserve);
  }
  if (!s) return nullptr;
  return std::make_unique<StagingLease>(shared_from_this(), staging_free_.get(),
                                        staging_.as<uint8_t>() + *s * dev_slot_bytes_, *s);
}

void DevicePool::reclaim_staging() { staging_free_->completed(ctx_->uploads_completed()); }

void DevicePool::finish_uploads() {
  ctx_->wait_upload();
  staging_free_->completed(ctx_->uploads_completed());
}

void DevicePool::upload(std::vector<std::pair<std::unique_ptr<BrickBytes>, uint32_t>> copies) {
  if (copies.empty()) return;
  std::vector<std::pair<size_t, uint32_t>> at;
  for (auto& [lease, slot] : copies) {
    auto* l = dynamic_cast<StagingLease*>(lease.get());
    GL_CHECK(l);  // only this pool's staging slots are uploaded
    at.push_back({l->hand_over(), slot});
  }
  uint64_t n = 0;
  if (buffer_) {
    std::vector<VkBufferCopy> regions;
    for (auto [j, slot] : at) regions.push_back({j * dev_slot_bytes_, uint64_t(slot) * dev_slot_bytes_, dev_slot_bytes_});
    n = ctx_->submit_upload([&](VkCommandBuffer cb) {
      vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT,
                         VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT);
      vkCmdCopyBuffer(cb, staging_.get(), pool_buf_.get(), uint32_t(regions.size()), regions.data());
      vk::memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                         VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
    });
  } else {
    std::vector<VkBufferImageCopy> regions;
    for (auto [j, slot] : at) {
      VkBufferImageCopy r{};
      r.bufferOffset = j * dev_slot_bytes_;
      r.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      r.imageOffset = {int32_t(slot % px_) * S_, int32_t((slot / px_) % py_) * S_, int32_t(slot / (px_ * py_)) * S_};
      r.imageExtent = {uint32_t(S_), uint32_t(S_), uint32_t(S_)};
      regions.push_back(r);
    }
    n = ctx_->submit_upload([&](VkCommandBuffer cb) {
      atlas_barrier(cb, atlas_.get(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                    VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                    VK_ACCESS_TRANSFER_WRITE_BIT);
      vkCmdCopyBufferToImage(cb, staging_.get(), atlas_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                             uint32_t(regions.size()), regions.data());
      atlas_barrier(cb, atlas_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                    VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                    VK_ACCESS_SHADER_READ_BIT);
    });
  }
  // Submitting this one waited for the one before: its slots are free now, these once it is done.
  staging_free_->completed(n - 1);
  for (auto [j, slot] : at) staging_free_->uploading(j, n);
}

VkDescriptorImageInfo DevicePool::image_info() const {
  return {sampler_.get(), atlas_.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
}

}  // namespace gridleap
