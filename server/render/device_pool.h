#pragma once
// The brick pool of a device (design reference section 3.2), shared by every renderer in the
// process whose bricks fit it (same value format, brick edge, layout and budget): the storage
// (a 3D image atlas or a texel buffer of corner records), its slots (least recently used first,
// across every session), what each slot holds (which brick of which source, its value ranges),
// and the staging buffer uploads go through. What depends on a session's TF (page-table words,
// cell bits) stays with the session: two sessions with different TFs share the data.
//
// Not thread-safe by itself: a renderer holds lock() for all it does with the pool, from paging
// to the end of its pass's raycast, so no slot a pass in flight samples is ever evicted.
#include <vulkan/vulkan.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "render/brick_data.h"
#include "render/brick_pool.h"
#include "render/frame_renderer.h"
#include "render/pager.h"
#include "render/staging_slots.h"
#include "render/vk_context.h"

namespace gridleap {

struct DevicePoolSpec {
  PoolLayout layout = PoolLayout::Auto;  // Auto is resolved by DevicePool::resolve_layout
  VkFormat format = VK_FORMAT_R8_UNORM;  // the atlas's texel format (brick_data.h voxel_format)
  size_t value_bytes = 1;                // bytes of one value
  int brick = 32;                        // render brick edge b; slots are (b + 2 GHOST)^3
  uint64_t budget_mb = 256;
  auto operator<=>(const DevicePoolSpec&) const = default;
};

class DevicePool : public std::enable_shared_from_this<DevicePool> {
 public:
  // The process's pool for this context and spec (layout Auto resolved first), made on first
  // use. Throws UsageError when the layout cannot hold the budget, Error on device failure.
  static std::shared_ptr<DevicePool> shared(const std::shared_ptr<vk::Context>& ctx, DevicePoolSpec spec);
  // The layout shared() gives this spec (Auto resolved), with the same UsageError when the
  // layout cannot hold the budget: what a renderer compiles its pipelines for before the pool
  // exists (making the pool commits its memory, which on CPU drivers takes as long as compiling).
  static PoolLayout resolve_layout(const vk::Context& ctx, const DevicePoolSpec& spec);
  DevicePool(std::shared_ptr<vk::Context> ctx, const DevicePoolSpec& spec);  // spec.layout resolved
  DevicePool(const DevicePool&) = delete;
  DevicePool& operator=(const DevicePool&) = delete;

  std::unique_lock<std::mutex> lock() { return std::unique_lock<std::mutex>(mu_); }

  bool texel_buffer() const { return buffer_; }
  uint32_t slots() const { return slots_.slots(); }
  // Slots holding a brick, readable without lock() (metrics read it while passes run).
  uint32_t resident() const { return resident_.load(std::memory_order_relaxed); }
  int slot_edge() const { return S_; }
  size_t slot_bytes() const { return dev_slot_bytes_; }     // on the device (4x data for records)
  size_t data_bytes() const { return data_slot_bytes_; }    // a brick's values
  std::array<uint32_t, 3> atlas_slots() const { return {px_, py_, pz_}; }
  std::array<float, 3> atlas_inv() const;  // 1 / atlas texels per axis (exact: powers of two)

  // Sources are told apart by a small id: a slot holds BrickPool::key(source id, brick index).
  uint32_t source_id(const std::shared_ptr<BrickSource>& src);

  // The value ranges of a source's bricks read so far, by any renderer: a brick found empty
  // under a TF is not read again by the next session on the dataset (the store's index gives
  // only its disk brick's range, which is wider).
  std::unordered_map<uint32_t, std::array<float, 2>>& learned(uint32_t source) { return learned_[source]; }

  BrickPool& slots_lru() { return slots_; }
  SlotView slot_view() const { return {&slots_, gen_, range_}; }
  // The slot holding key, or BrickPool::kNone.
  uint32_t find(uint64_t key) const;
  // A slot for key (free, else least recently used outside the current round); the key it held
  // goes to *evicted. kNone when every slot is pinned or protected.
  uint32_t allocate(uint64_t key, uint64_t* evicted);
  // What a slot's brick holds: its raw value range and its cells' quantised ranges (cells_q:
  // kCellRangeValues per cell, render/brick_data.h). Changes the slot's generation.
  void set_contents(uint32_t slot, std::array<float, 2> range, const uint16_t* cells_q);
  std::array<float, 2> range(uint32_t slot) const { return range_[slot]; }
  const uint16_t* cells_q(uint32_t slot) const { return cell_q_.data() + size_t(slot) * ncells_ * kCellRangeValues; }
  // Changes whenever the slot's contents do: sessions compare it with what they last saw.
  uint64_t generation(uint32_t slot) const { return gen_[slot]; }
  size_t cells_per_slot() const { return ncells_; }

  // Bricks that a renderer's pager is loading, so that renderers of one dataset do not each
  // load the same brick at once (the others find it in the pool when it lands). A renderer
  // states all of its claims at once, each pass; an empty list lets go of them.
  uint32_t new_claimant() { return next_claimant_++; }
  void set_claims(uint32_t claimant, const std::vector<uint64_t>& keys);
  bool claimed_by_other(uint32_t claimant, uint64_t key) const;

  // Marks of raycast passes, increasing across every session (so LRU compares them).
  uint32_t next_pass_mark();

  // A staging slot for a brick's bytes, held until upload() takes it or the result is
  // destroyed; none when no slot is free (outside the reserve unless from_reserve, which render
  // threads use: they may reclaim_staging() first). Thread-safe without lock(): the pager's
  // threads load into it.
  std::unique_ptr<BrickBytes> lease_staging(bool from_reserve);
  size_t staging_slots() const { return staging_free_->slots(); }
  // Copies the leased staging slots to pool slots (pairs of lease, pool slot) without waiting:
  // passes submitted after it sample the new contents. The slots are free again once the
  // device has finished the copy (its fence), not by a wait on each submission.
  void upload(std::vector<std::pair<std::unique_ptr<BrickBytes>, uint32_t>> copies);
  // Frees the staging slots of uploads that have completed, asking the device without waiting.
  // Render threads only (it takes the queue's lock, which a submission holds while it waits):
  // the loaders see the slots this frees.
  void reclaim_staging();
  // Waits for the upload in flight, freeing its staging slots.
  void finish_uploads();
  ~DevicePool() { ctx_->wait_upload(); }

  // The descriptor of the pool's binding (BIND_POOL or BIND_POOL_BUFFER).
  VkDescriptorImageInfo image_info() const;
  VkBufferView buffer_view() const { return pool_view_.get(); }

 private:
  std::shared_ptr<vk::Context> ctx_;
  std::mutex mu_;
  bool buffer_ = false;
  int S_ = 36;
  size_t data_slot_bytes_ = 0, dev_slot_bytes_ = 0;
  uint32_t px_ = 1, py_ = 1, pz_ = 1;          // slots per atlas axis
  std::array<uint32_t, 3> extent_{1, 1, 1};    // the atlas's texels per axis (powers of two)
  vk::Image3D atlas_;
  vk::Buffer pool_buf_;
  vk::UBufferView pool_view_;
  vk::USampler sampler_;
  vk::Buffer staging_;
  std::unique_ptr<StagingSlots> staging_free_;  // which staging slots are free
  BrickPool slots_;
  std::unordered_map<uint64_t, uint32_t> where_;  // key -> slot
  std::vector<std::array<float, 2>> range_;
  size_t ncells_ = 0;
  std::vector<uint16_t> cell_q_;
  std::vector<uint64_t> gen_;
  uint64_t next_gen_ = 1;
  uint32_t pass_mark_ = 0;
  std::vector<std::weak_ptr<BrickSource>> sources_;  // index: source id
  std::vector<std::unordered_map<uint32_t, std::array<float, 2>>> learned_;  // index: source id
  std::atomic<uint32_t> resident_{0};  // slots_.used(), as of the last change
  uint32_t next_claimant_ = 1;
  std::unordered_map<uint64_t, uint32_t> claims_;                // key -> claimant
  std::unordered_map<uint32_t, std::vector<uint64_t>> claimed_;  // claimant -> its keys
};

}  // namespace gridleap
