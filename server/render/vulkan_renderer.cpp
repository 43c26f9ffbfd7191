#include "render/vulkan_renderer.h"

// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include <vulkan/vulkan.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <functional>
#include <future>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/thread_pool.h"
#include "core/volume.h"
#include "gridleap_shared.h"
#include "render/brick_data.h"
#include "render/brick_pool.h"
#include "render/device_pool.h"
#include "render/classify.h"
#include "render/empty_radius.h"
#include "render/page_table.h"
#include "render/pipeline_library.h"
#include "render/ray_bounds.h"
#include "render/request_order.h"
#include "render/vk_context.h"

namespace gridleap {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

uint32_t resident_word(uint32_t slot) { return gpu::PT_RESIDENT | slot; }
uint32_t flag_of(uint32_t w) { return w & gpu::PT_FLAG_MASK; }

class VulkanRenderer final : public FrameRenderer {
 public:
  VulkanRenderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg);
  ~VulkanRenderer() override;

  void begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) override;
  bool pass(PassStats* stats) override;
  const ImageRGBA& image() const override;
  const std::vector<float>& depth_layer() const override;
  const std::vector<float>& lod_layer() const override;
  const std::vector<float>& class_layer() const override;
  const BrickSource& source() const override { return *src_; }

 private:
  void create_pipeline();
  void resize_outputs(int w, int h);
  void update_descriptors();
  void load_coarsest();
  // Reads the bricks (page indices) into staging, classifies them on arrival and uploads the
  // non-empty ones. Under the pool's lock.
  void page_in(std::vector<uint32_t> indices, PassStats& ps, bool pin);
  void read_to_staging(const uint32_t* idx, size_t n, std::array<float, 2>* ranges, uint16_t* cellq);
  // Brings this renderer's page table up to date with the shared pool: slots that other
  // renderers refilled drop out, slots that now hold bricks of this source map in (under this
  // renderer's TF). Under the pool's lock, before every pass.
  void sync_pool();
  // Points page-table entry i at slot s (or marks it empty under the TF).
  void map_slot(uint32_t s, uint32_t i);
  void reclassify(const TransferFunction& tf);
  void write_cell_bits(uint32_t slot);
  void stop_classifier();
  void apply_classifier_results();
  void check_validation(const char* where);
  void fill_layers() const;
  size_t raster_index(size_t i) const;
  void write_uniforms(int rw, int rh);
  void write_tile_ranges(int rw, int rh);
  // FrameUniforms.params.z: the LOD factor f / s0 (perspective) or the level (orthographic).
  double lod_param() const;
  uint32_t frame_flags() const;
  vk::PipelineKey pipeline_key(uint32_t flags) const;
  void record_raycast(uint32_t flags, int rw, int rh);
  uint32_t* pages() const { return pages_.as<uint32_t>(); }

  std::shared_ptr<BrickSource> src_;
  RendererConfig cfg_;
  SourceInfo info_;
  VoxelFormat vf_;
  PageLayout layout_;
  int b_ = 32, S_ = 36;
  size_t slot_voxels_ = 0, slot_bytes_ = 0;  // a render brick's voxels and data bytes
  size_t dev_slot_bytes_ = 0;  // bytes of a pool slot on the device: slot_bytes_, or 4x for the corner buffer
  uint32_t wg_x_ = 8, wg_y_ = 8;

  std::shared_ptr<vk::Context> ctxp_;  // the process's context for the device (Context::shared)
  vk::Context& ctx_;
  bool buffer_pool_ = false;  // pool in a texel buffer of corner records (manual trilinear) instead of the atlas
  std::shared_ptr<DevicePool> pool_;  // shared with every renderer of the process that fits it
  uint32_t source_id_ = 0;            // this source in the pool's keys
  std::vector<uint32_t> mine_;        // per slot: the brick of this source it holds that the page table maps, or kNone
  std::vector<uint64_t> seen_;        // per slot: its generation when this renderer last looked
  std::vector<uint32_t> pinned_;      // slots this renderer pinned (its coarsest level)
  vk::Buffer uniforms_, pages_, hash_, rays_, color_, layers_, tf_buf_, slot_use_, counters_, ray_list_;
  vk::Buffer tile_range_;       // per RAY_TILE tile of the raster, where its rays may meet anything (ray_bounds.h)
  vk::Buffer tile_list_;        // a first pass's tiles: those with a range, then the others
  uint32_t tiles_live_ = 0, tiles_empty_ = 0;  // counts of the two parts of tile_list_
  bool ray_bounds_ = true;      // GRIDLEAP_VK_RAY_BOUNDS=0: every tile's range is everything (benchmarks)
  VkPipelineLayout playout_ = VK_NULL_HANDLE;  // the library's, for this pool layout
  vk::UDescriptorPool dpool_;
  VkDescriptorSet dset_ = VK_NULL_HANDLE;

  // Cells (shaders' CELL): per axis, per slot, the GPU's bits (the pool keeps their ranges).
  int cb_ = 8;
  size_t ncells_ = 512, cwords_ = 16;
  double q_min_ = 0, q_scale_ = 0;                     // q = (value - q_min_) * q_scale_
  vk::Buffer cells_;
  std::unordered_map<uint32_t, std::array<float, 2>> learned_;  // ranges of bricks read so far
  ThreadPool workers_;

  // Frame state.
  Camera cam_;
  FrameParams p_;
  Classify cls_;
  bool have_tf_ = false;
  std::string tf_key_;
  bool frame_started_ = false;
  bool reset_rays_ = true;
  uint32_t listed_ = 0;     // rays the last pass left unfinished: the next resuming pass runs these
  uint32_t list_half_ = 0;  // which half of ray_list_ holds them
  std::vector<uint32_t> pending_;  // bricks the last pass asked for, paged in by the next one
  uint64_t pending_mark_ = 0;      // that pass's use mark
  uint32_t pass_counter_ = 0;
  int out_w_ = 0, out_h_ = 0;
  int rw_ = 0, rh_ = 0;         // raster of the last pass: the frame's, or a preview's
  bool preview_next_ = false;   // the frame's next pass is its preview

  // Background classification after a TF change (section 3.3).
  std::thread cls_thread_;
  std::atomic<bool> cls_cancel_{false};
  std::mutex cls_mu_;
  std::condition_variable cls_cv_;
  bool cls_running_ = false;  // under cls_mu_: the background classification has not finished
  std::vector<std::pair<uint32_t, uint32_t>> cls_results_;  // page index, word

  mutable bool image_dirty_ = true, layers_dirty_ = true;
  mutable ImageRGBA image_;
  mutable std::vector<float> depth_, lod_, class_;
};

VulkanRenderer::VulkanRenderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg)
    : src_(std::move(src)),
      cfg_(cfg),
      info_(src_->info()),
      vf_(voxel_format(info_.dtype)),
      ctxp_(vk::Context::shared(cfg.validation, cfg.device)),
      ctx_(*ctxp_),
      workers_(cfg.threads) {
  if (cfg.brick != 16 && cfg.brick != 32 && cfg.brick != 64)
    throw UsageError("--brick " + std::to_string(cfg.brick) + ": must be 16, 32 or 64");
  if (cfg.hash_size < 1) throw UsageError("--hash-size: must be at least 1");
  if (cfg.pool_mb < 1) throw UsageError("--pool-mb: must be at least 1");
  if (info_.levels.empty()) throw Error(info_.spec + ": source has no levels");
  if (info_.levels.size() > gpu::MAX_LEVELS)
    throw Error(info_.spec + ": " + std::to_string(info_.levels.size()) + " levels exceed the renderer's " +
                std::to_string(gpu::MAX_LEVELS));
  b_ = cfg.brick;
  S_ = b_ + 2 * int(gpu::GHOST);
  layout_ = PageLayout(info_.levels, b_);
  slot_voxels_ = size_t(S_) * S_ * S_;
  slot_bytes_ = slot_voxels_ * vf_.bytes;

  if (const char* wg = std::getenv("GRIDLEAP_VK_WORKGROUP"); wg && *wg) {
    unsigned x = 0, y = 0;
    if (std::sscanf(wg, "%ux%u", &x, &y) != 2 || x * y == 0 || x * y > 1024)
      throw UsageError(std::string("GRIDLEAP_VK_WORKGROUP: '") + wg + "' is not WxH");
    wg_x_ = x;
    wg_y_ = y;
  }

  if (const char* rb = std::getenv("GRIDLEAP_VK_RAY_BOUNDS"); rb && *rb) {
    std::string v(rb);
    if (v != "0" && v != "1") throw UsageError("GRIDLEAP_VK_RAY_BOUNDS: '" + v + "' is neither 0 nor 1");
    ray_bounds_ = v == "1";
  }

  DevicePoolSpec spec;
  spec.layout = cfg.pool_layout;
  spec.format = vf_.format;
  spec.value_bytes = vf_.bytes;
  spec.brick = b_;
  spec.budget_mb = cfg.pool_mb;
  pool_ = DevicePool::shared(ctxp_, spec);
  buffer_pool_ = pool_->texel_buffer();
  dev_slot_bytes_ = pool_->slot_bytes();
  const uint32_t slots = pool_->slots();
  const LevelLayout& top = layout_.level(layout_.levels() - 1);
  uint64_t coarsest = uint64_t(top.grid[0] * top.grid[1] * top.grid[2]);
  if (slots < coarsest + 1)
    throw UsageError("--pool-mb " + std::to_string(cfg.pool_mb) + ": too small to hold the coarsest level (" +
                     std::to_string(coarsest) + " bricks of " + std::to_string(dev_slot_bytes_) + " bytes) and one more");
  const auto& lim = ctx_.props().limits;
  uint64_t pt_bytes = layout_.total() * 4;
  if (pt_bytes > lim.maxStorageBufferRange)
    throw Error("vulkan: page table of " + std::to_string(layout_.total()) + " bricks exceeds the device's " +
                std::to_string(lim.maxStorageBufferRange) + "-byte storage buffers; use a larger --brick");
  mine_.assign(slots, BrickPool::kNone);
  seen_.assign(slots, 0);
  GL_CHECK(b_ % int(gpu::CELL) == 0);
  cb_ = b_ / int(gpu::CELL);
  ncells_ = size_t(cb_) * cb_ * cb_;
  cwords_ = (ncells_ * gpu::CELL_BITS + 31) / 32;
  q_min_ = info_.value_range[0];
  double q_span = info_.value_range[1] - info_.value_range[0];
  q_scale_ = q_span > 0 ? 65535.0 / q_span : 0.0;

  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT |
                                     VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  uniforms_ = vk::Buffer(ctx_, sizeof(gpu::FrameUniforms), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
  pages_ = vk::Buffer(ctx_, pt_bytes, storage, true);
  std::memset(pages_.mapped(), 0, pt_bytes);
  hash_ = vk::Buffer(ctx_, uint64_t(cfg.hash_size) * 8, storage, true);
  tf_buf_ = vk::Buffer(ctx_, gpu::TF_ENTRIES * 16, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
  std::memset(tf_buf_.mapped(), 0, gpu::TF_ENTRIES * 16);
  slot_use_ = vk::Buffer(ctx_, uint64_t(slots) * 4, storage, true);
  std::memset(slot_use_.mapped(), 0, uint64_t(slots) * 4);
  counters_ = vk::Buffer(ctx_, sizeof(gpu::Counters), storage, true);
  cells_ = vk::Buffer(ctx_, uint64_t(slots) * cwords_ * 4, storage, true);
  std::memset(cells_.mapped(), 0, uint64_t(slots) * cwords_ * 4);  // every cell visible (radius 0) until classified

  create_pipeline();
  // The pipeline of the usual frame (perspective, greedy, unshaded) compiles while the pool is
  // committed and the coarsest level loaded: on CPU drivers compiling takes as long as both.
  std::future<VkPipeline> usual = std::async(std::launch::async, [this] {
    return ctx_.pipelines().get(pipeline_key(gpu::FRAME_GREEDY | gpu::FRAME_FRESH));
  });
  resize_outputs(1, 1);

  load_coarsest();
  usual.get();
  check_validation("initialisation");
  // The passes after a frame's first resume their rays: that variant compiles in the background.
  // So do, after it, the usual first pass's variant for tiles whose rays meet nothing; one
  // compilation at a time, so that the first image does not wait for the CPU.
  ctx_.pipelines().prefetch(
      {pipeline_key(gpu::FRAME_GREEDY), pipeline_key(gpu::FRAME_GREEDY | gpu::FRAME_FRESH | gpu::FRAME_EMPTY)});
}

VulkanRenderer::~VulkanRenderer() {
  stop_classifier();
  {
    auto lk = pool_->lock();
    for (uint32_t s : pinned_) pool_->slots_lru().unpin(s);
  }
  vkDeviceWaitIdle(ctx_.device());
}

void VulkanRenderer::create_pipeline() {
  VkDevice dev = ctx_.device();
  playout_ = ctx_.pipelines().layout(buffer_pool_);
  VkDescriptorSetLayout dsl = ctx_.pipelines().set_layout(buffer_pool_);
  VkDescriptorPoolSize sizes[4] = {{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 2},
                                   {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1},
                                   {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, BINDING_COUNT},
                                   {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, 1}};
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

vk::PipelineKey VulkanRenderer::pipeline_key(uint32_t flags) const {
  return {buffer_pool_, {wg_x_, wg_y_, uint32_t(vf_.bytes), flags, uint32_t(layout_.levels()), uint32_t(b_)}};
}

void VulkanRenderer::resize_outputs(int w, int h) {
  if (w == out_w_ && h == out_h_) return;
  uint64_t n = uint64_t(w) * uint64_t(h);
  uint64_t ray_bytes = n * sizeof(gpu::RayState);
  if (ray_bytes > ctx_.props().limits.maxStorageBufferRange)
    throw UsageError("--size " + std::to_string(w) + "x" + std::to_string(h) + ": too large for the device's storage buffers");
  vkDeviceWaitIdle(ctx_.device());
  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  rays_ = vk::Buffer(ctx_, ray_bytes, storage, false);
  color_ = vk::Buffer(ctx_, n * 16, storage, true);
  layers_ = vk::Buffer(ctx_, n * 16, storage, true);
  ray_list_ = vk::Buffer(ctx_, 2 * n * 4, storage, false);
  uint64_t tiles = uint64_t((w + gpu::RAY_TILE - 1) / gpu::RAY_TILE) * uint64_t((h + gpu::RAY_TILE - 1) / gpu::RAY_TILE);
  tile_range_ = vk::Buffer(ctx_, tiles * 8, storage, true);
  tile_list_ = vk::Buffer(ctx_, tiles * 4, storage, true);
  out_w_ = w;
  out_h_ = h;
  update_descriptors();
}

void VulkanRenderer::update_descriptors() {
  VkDescriptorBufferInfo bi[BINDING_COUNT]{};
  auto set_buf = [&](uint32_t b, const vk::Buffer& buf) { bi[b] = {buf.get(), 0, VK_WHOLE_SIZE}; };
  set_buf(BIND_FRAME, uniforms_);
  set_buf(BIND_PAGES, pages_);
  set_buf(BIND_HASH, hash_);
  set_buf(BIND_RAYS, rays_);
  set_buf(BIND_COLOR, color_);
  set_buf(BIND_LAYERS, layers_);
  set_buf(BIND_TF, tf_buf_);
  set_buf(BIND_SLOT_USE, slot_use_);
  set_buf(BIND_COUNTERS, counters_);
  set_buf(BIND_CELLS, cells_);
  set_buf(BIND_RAY_LIST, ray_list_);
  set_buf(BIND_TILE_RANGE, tile_range_);
  set_buf(BIND_TILE_LIST, tile_list_);
  VkDescriptorImageInfo ii = pool_->image_info();
  VkBufferView pv = pool_->buffer_view();
  std::vector<VkWriteDescriptorSet> writes;
  for (uint32_t b = 0; b < BINDING_COUNT; ++b) {
    if (b == (buffer_pool_ ? BIND_POOL : BIND_POOL_BUFFER)) continue;
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = dset_;
    w.dstBinding = b;
    w.descriptorCount = 1;
    w.descriptorType = vk::PipelineLibrary::binding_type(b);
    if (b == BIND_POOL) w.pImageInfo = &ii;
    else if (b == BIND_POOL_BUFFER) w.pTexelBufferView = &pv;
    else w.pBufferInfo = &bi[b];
    writes.push_back(w);
  }
  vkUpdateDescriptorSets(ctx_.device(), uint32_t(writes.size()), writes.data(), 0, nullptr);
}

void VulkanRenderer::load_coarsest() {
  int L = layout_.levels() - 1;
  const LevelLayout& l = layout_.level(L);
  std::vector<uint32_t> idx;
  for (int64_t z = 0; z < l.grid[2]; ++z)
    for (int64_t y = 0; y < l.grid[1]; ++y)
      for (int64_t x = 0; x < l.grid[0]; ++x) idx.push_back(layout_.index(L, {x, y, z}));
  PassStats ignored;
  auto lk = pool_->lock();
  source_id_ = pool_->source_id(src_);
  sync_pool();
  pool_->slots_lru().begin_round(2ull * pool_->next_pass_mark() + 2);
  page_in(idx, ignored, true);
}

void VulkanRenderer::map_slot(uint32_t s, uint32_t i) {
  uint32_t* pt = pages();
  auto r = pool_->range(s);
  learned_[i] = r;
  if (have_tf_ && cls_.empty(r[0], r[1])) {
    pt[i] = gpu::PT_EMPTY;
    return;
  }
  pt[i] = resident_word(s);
  mine_[s] = i;
}

void VulkanRenderer::sync_pool() {
  uint32_t* pt = pages();
  BrickPool& lru = pool_->slots_lru();
  std::vector<uint32_t> fresh;
  for (uint32_t s = 0; s < pool_->slots(); ++s) {
    uint64_t g = pool_->generation(s);
    if (g == seen_[s]) continue;
    seen_[s] = g;
    if (mine_[s] != BrickPool::kNone) {
      pt[mine_[s]] = gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY;
      mine_[s] = BrickPool::kNone;
    }
    uint64_t k = lru.brick_of(s);
    if (k == BrickPool::kNoKey || DevicePool::source_of(k) != source_id_) continue;
    uint32_t i = DevicePool::brick_of_key(k);
    if (flag_of(pt[i]) != gpu::PT_MISSING) continue;
    map_slot(s, i);
    if (mine_[s] == i) fresh.push_back(s);
  }
  workers_.parallel_for(fresh.size(), [&](size_t j) { write_cell_bits(fresh[j]); });
}

// Reads bricks (page indices) on the workers into the pool's staging slots 0..n-1, as the pool
// stores them (int16 shifted to uint16, corner records for the texel buffer), with the value
// ranges of each brick and of its cells.
void VulkanRenderer::read_to_staging(const uint32_t* idx, size_t n, std::array<float, 2>* ranges, uint16_t* cellq) {
  uint8_t* stage = pool_->staging();
  workers_.parallel_for(n, [&](size_t j) {
    int L;
    Dims3 bk;
    GL_CHECK(layout_.decode(idx[j], &L, &bk));
    // The buffer pool's records are built from the brick read into a scratch buffer.
    std::vector<uint8_t> scratch(buffer_pool_ ? slot_bytes_ : 0);
    void* out = buffer_pool_ ? static_cast<void*>(scratch.data()) : stage + j * dev_slot_bytes_;
    src_->read_brick(L, bk, b_, int(gpu::GHOST), out);
    ranges[j] = brick_minmax(info_.dtype, out, slot_voxels_);
    cell_ranges(info_.dtype, out, S_, cb_, q_min_, q_scale_, cellq + j * ncells_ * 2);
    if (info_.dtype == DType::I16) {
      auto* v = static_cast<uint16_t*>(out);
      for (size_t q = 0; q < slot_voxels_; ++q) v[q] ^= 0x8000u;
    }
    if (buffer_pool_) expand_corners(vf_.bytes, out, S_, stage + j * dev_slot_bytes_);
  });
}

void VulkanRenderer::page_in(std::vector<uint32_t> indices, PassStats& ps, bool pin) {
  uint32_t* pt = pages();
  // Classify what we can without reading: known ranges make a missing brick empty at once.
  auto t_cls = Clock::now();
  std::vector<uint32_t> todo;
  for (uint32_t i : indices) {
    uint32_t w = pt[i];
    if (!pin && flag_of(w) != gpu::PT_MISSING) continue;
    // In the pool already (its other users loaded it): mapped, not read again.
    if (uint32_t have = pool_->find(DevicePool::key(source_id_, i)); have != BrickPool::kNone) {
      if (pin) {
        pool_->slots_lru().pin(have);
        pinned_.push_back(have);
      }
      map_slot(have, i);
      if (mine_[have] == i) write_cell_bits(have);
      continue;
    }
    if (!pin && have_tf_) {
      std::optional<std::array<double, 2>> r;
      if (auto it = learned_.find(i); it != learned_.end()) {
        r = std::array<double, 2>{it->second[0], it->second[1]};
      } else if (!(w & gpu::PT_MISSING_NONEMPTY)) {
        int L;
        Dims3 bk;
        if (layout_.decode(i, &L, &bk)) r = src_->brick_range(L, bk, b_, int(gpu::GHOST));
      }
      if (r && cls_.empty((*r)[0], (*r)[1])) {
        pt[i] = gpu::PT_EMPTY;
        continue;
      }
    }
    todo.push_back(i);
  }
  ps.classify_ms += ms_since(t_cls);
  if (todo.empty()) return;

  // Not cut to the free slots: bricks found empty once read take none, and on sparse data most
  // requests are such (reading stops below when the pool has no slot left).

  CacheStats c0 = src_->cache_stats();
  double read_wall = 0;
  const size_t staging_slots = pool_->staging_slots();
  for (size_t base = 0; base < todo.size(); base += staging_slots) {
    size_t n = std::min(staging_slots, todo.size() - base);
    std::vector<std::array<float, 2>> ranges(n);
    std::vector<uint16_t> cellq(n * ncells_ * 2);
    auto t_read = Clock::now();
    read_to_staging(todo.data() + base, n, ranges.data(), cellq.data());
    read_wall += ms_since(t_read);

    auto t_up = Clock::now();
    std::vector<std::pair<size_t, uint32_t>> copies;
    std::vector<std::pair<uint32_t, uint32_t>> words;
    std::vector<uint32_t> cells_todo;
    bool full = false;
    for (size_t j = 0; j < n; ++j) {
      uint32_t i = todo[base + j];
      learned_[i] = ranges[j];
      bool empty = have_tf_ && cls_.empty(ranges[j][0], ranges[j][1]);
      if (empty && !pin) {
        words.push_back({i, gpu::PT_EMPTY});
        continue;
      }
      uint64_t evicted = BrickPool::kNoKey;
      uint32_t slot = pool_->allocate(DevicePool::key(source_id_, i), &evicted);
      if (slot == BrickPool::kNone) {  // every slot left is needed by this pass
        full = true;
        continue;
      }
      // The slot's last brick: this renderer's page table lets go of it now, other renderers'
      // when they see the slot's new generation (sync_pool).
      if (evicted != BrickPool::kNoKey) ++ps.bricks_evicted;
      if (mine_[slot] != BrickPool::kNone) {
        pt[mine_[slot]] = gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY;
        mine_[slot] = BrickPool::kNone;
      }
      if (pin) {
        pool_->slots_lru().pin(slot);
        pinned_.push_back(slot);
      }
      pool_->set_contents(slot, ranges[j], cellq.data() + j * ncells_ * 2);
      seen_[slot] = pool_->generation(slot);
      copies.push_back({j, slot});
      if (!empty) {
        mine_[slot] = i;
        cells_todo.push_back(slot);
      }
      words.push_back({i, empty ? gpu::PT_EMPTY : resident_word(slot)});
      ++ps.bricks_loaded;
    }
    pool_->upload(copies);
    for (uint32_t slot : cells_todo) write_cell_bits(slot);
    for (auto [i, w] : words) pt[i] = w;
    ps.upload_ms += ms_since(t_up);
    if (full) break;
  }
  CacheStats c1 = src_->cache_stats();
  ps.cache_hits += c1.hits - c0.hits;
  ps.cache_misses += c1.misses - c0.misses;
  double io = c1.io_ms - c0.io_ms, dec = c1.decompress_ms - c0.decompress_ms;
  if (io > 0 || dec > 0) {
    ps.io_ms += io;
    ps.decompress_ms += dec;
  } else {
    ps.io_ms += read_wall;  // procedural sources: generating is their I/O
  }
}

void VulkanRenderer::write_cell_bits(uint32_t slot) {
  uint32_t* w = cells_.as<uint32_t>() + size_t(slot) * cwords_;
  std::fill(w, w + cwords_, 0u);
  if (!have_tf_) return;  // radius 0: every cell visible
  const uint16_t* q = pool_->cells_q(slot);
  double step = q_scale_ > 0 ? 1.0 / q_scale_ : 0.0;
  std::vector<uint8_t> vis(ncells_);
  for (size_t c = 0; c < ncells_; ++c) vis[c] = cls_.visible(q_min_ + q[2 * c] * step, q_min_ + q[2 * c + 1] * step);
  std::vector<uint8_t> d = empty_radius(vis, cb_, uint8_t(gpu::CELL_RADIUS_MAX));
  constexpr size_t per_word = 32 / gpu::CELL_BITS;
  for (size_t c = 0; c < ncells_; ++c) w[c / per_word] |= uint32_t(d[c]) << (gpu::CELL_BITS * (c % per_word));
}

void VulkanRenderer::stop_classifier() {
  if (cls_thread_.joinable()) {
    cls_cancel_ = true;
    cls_thread_.join();
  }
  cls_cancel_ = false;
  std::lock_guard<std::mutex> lk(cls_mu_);
  cls_results_.clear();
}

void VulkanRenderer::reclassify(const TransferFunction& tf) {
  stop_classifier();
  cls_.set(tf, tf.effective_range(info_.value_range));
  have_tf_ = true;

  // Bricks in the pool and those read before are classified here from their known ranges
  // (bounded by what was loaded); everything else becomes missing until the background pass or
  // a request classifies it. Slots are never released: other renderers may use them.
  uint32_t* pt = pages();
  uint64_t total = layout_.total();
  std::fill(pt, pt + total, gpu::PT_MISSING);
  std::fill(mine_.begin(), mine_.end(), BrickPool::kNone);
  {
    auto lk = pool_->lock();
    BrickPool& lru = pool_->slots_lru();
    for (uint32_t s = 0; s < pool_->slots(); ++s) {
      seen_[s] = pool_->generation(s);
      uint64_t k = lru.brick_of(s);
      if (k != BrickPool::kNoKey && DevicePool::source_of(k) == source_id_) map_slot(s, DevicePool::brick_of_key(k));
    }
    for (const auto& [i, rg] : learned_)
      if (flag_of(pt[i]) == gpu::PT_MISSING)
        pt[i] = cls_.empty(rg[0], rg[1]) ? gpu::PT_EMPTY : (gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY);
    // Each slot's cell radii are a small distance transform: spread over the workers.
    std::vector<uint32_t> occupied;
    for (uint32_t s = 0; s < pool_->slots(); ++s)
      if (mine_[s] != BrickPool::kNone) occupied.push_back(s);
    workers_.parallel_for(occupied.size(), [&](size_t j) { write_cell_bits(occupied[j]); });
  }

  // Sources whose ranges are known without reading (a store's index) get a background pass,
  // coarsest level first; procedural ones are classified as their bricks arrive.
  int top = layout_.levels() - 1;
  if (!src_->brick_range(top, {0, 0, 0}, b_, int(gpu::GHOST))) return;
  Classify c = cls_;
  {
    std::lock_guard<std::mutex> lk(cls_mu_);
    cls_running_ = true;
  }
  cls_thread_ = std::thread([this, c]() {
    std::vector<std::pair<uint32_t, uint32_t>> chunk;
    for (int L = layout_.levels() - 1; L >= 0 && !cls_cancel_; --L) {
      const LevelLayout& l = layout_.level(L);
      for (int64_t z = 0; z < l.grid[2] && !cls_cancel_; ++z)
        for (int64_t y = 0; y < l.grid[1] && !cls_cancel_; ++y) {
          for (int64_t x = 0; x < l.grid[0]; ++x) {
            auto r = src_->brick_range(L, {x, y, z}, b_, int(gpu::GHOST));
            if (!r) continue;
            uint32_t w = c.empty((*r)[0], (*r)[1]) ? gpu::PT_EMPTY : (gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY);
            chunk.push_back({layout_.index(L, {x, y, z}), w});
          }
          if (chunk.size() >= 4096) {
            std::lock_guard<std::mutex> lk(cls_mu_);
            cls_results_.insert(cls_results_.end(), chunk.begin(), chunk.end());
            chunk.clear();
          }
        }
    }
    std::lock_guard<std::mutex> lk(cls_mu_);
    cls_results_.insert(cls_results_.end(), chunk.begin(), chunk.end());
    cls_running_ = false;
    cls_cv_.notify_all();
  });
}

void VulkanRenderer::apply_classifier_results() {
  std::vector<std::pair<uint32_t, uint32_t>> res;
  {
    std::lock_guard<std::mutex> lk(cls_mu_);
    res.swap(cls_results_);
  }
  uint32_t* pt = pages();
  // Only words still missing change: a brick loaded meanwhile keeps its slot.
  for (auto [i, w] : res)
    if (flag_of(pt[i]) == gpu::PT_MISSING) pt[i] = w;
}

void VulkanRenderer::begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) {
  validate_camera(cam);
  if (p.width < 1 || p.height < 1 || p.width > 16384 || p.height > 16384)
    throw UsageError("--size " + std::to_string(p.width) + "x" + std::to_string(p.height) + ": out of range");
  if (!(p.step > 0) || !std::isfinite(p.step)) throw UsageError("--step: must be a positive number");
  if (!(p.ert > 0 && p.ert <= 1)) throw UsageError("--ert: must be in (0, 1]");
  if (!(p.pixel_error > 0) || !std::isfinite(p.pixel_error)) throw UsageError("--pixel-error: must be positive");
  if (p.max_passes < 1) throw UsageError("--max-passes: must be at least 1");
  if (p.preview < 0 || p.preview > 64) throw UsageError("--preview " + std::to_string(p.preview) + ": must be 0 to 64");
  resize_outputs(p.width, p.height);
  cam_ = cam;
  p_ = p;
  std::string key = tf_digest(tf);
  if (!have_tf_ || key != tf_key_) {
    reclassify(tf);
    tf_key_ = key;
  }
  // Opacity per sample of spacing Delta = step * delta: alpha = 1 - (1 - a)^step (model section
  // 3), baked once per frame so the shader needs no pow at level 0.
  auto baked = tf.bake(int(gpu::TF_ENTRIES));
  auto* entry = tf_buf_.as<uint32_t>();
  const double rgb_max = double((1u << gpu::TF_RGB_BITS) - 1);
  for (size_t i = 0; i < baked.size(); ++i) {
    const auto& e = baked[i];
    uint32_t rgb = 0;
    for (int c = 0; c < 3; ++c)
      rgb |= uint32_t(std::lround(std::clamp(double(e[c]), 0.0, 1.0) * rgb_max)) << (c * gpu::TF_RGB_BITS);
    float a = float(1.0 - std::pow(1.0 - std::min(double(e[3]), 1.0), p.step));
    uint32_t abits;
    std::memcpy(&abits, &a, 4);
    entry[4 * i] = rgb;
    entry[4 * i + 1] = abits;
    entry[4 * i + 2] = entry[4 * i + 3] = 0;
  }
  frame_started_ = true;
  reset_rays_ = true;
  preview_next_ = p.preview > 1;
  rw_ = p.width;
  rh_ = p.height;
  image_dirty_ = layers_dirty_ = true;
}

uint32_t VulkanRenderer::frame_flags() const {
  uint32_t flags = 0;
  if (cam_.projection == Projection::Orthographic) flags |= gpu::FRAME_ORTHO;
  if (p_.shading) flags |= gpu::FRAME_SHADING;
  if (p_.full_res) flags |= gpu::FRAME_FULL_RES;
  if (p_.strategy == Strategy::Greedy) flags |= gpu::FRAME_GREEDY;
  if (p_.debug == DebugView::Classification) flags |= gpu::FRAME_DEBUG_CLASS;
  if (p_.debug == DebugView::Lod) flags |= gpu::FRAME_DEBUG_LOD;
  // A frame's first pass starts every ray afresh: its pipeline reads no ray state (and the
  // buffer needs no clearing), and writes every ray's.
  if (reset_rays_) flags |= gpu::FRAME_FRESH;
  return flags;
}

double VulkanRenderer::lod_param() const {
  VolumeGeometry geo = volume_geometry(info_.dims, info_.spacing);
  if (cam_.projection == Projection::Orthographic)
    return std::floor(std::log2(cam_.height * p_.pixel_error / (p_.height * geo.delta)));
  return 2.0 * std::tan(cam_.fov_y * M_PI / 360.0) * p_.pixel_error / p_.height / geo.delta;
}

void VulkanRenderer::write_uniforms(int rw, int rh) {
  gpu::FrameUniforms u{};
  CameraFrame cf = camera_frame(cam_);
  VolumeGeometry geo = volume_geometry(info_.dims, info_.spacing);
  double tan_half = std::tan(cam_.fov_y * M_PI / 360.0);
  u.eye = {float(cam_.eye.x), float(cam_.eye.y), float(cam_.eye.z), 0};
  u.fwd = {float(cf.f.x), float(cf.f.y), float(cf.f.z), float(tan_half)};
  u.right = {float(cf.r.x), float(cf.r.y), float(cf.r.z), float(double(p_.width) / p_.height)};
  u.up = {float(cf.u.x), float(cf.u.y), float(cf.u.z), float(cam_.height)};
  u.half_size = {float(geo.half.x), float(geo.half.y), float(geo.half.z), float(geo.delta)};
  u.params = {float(p_.step), float(p_.ert), float(lod_param()), 0};
  auto r = cls_.tf().effective_range(info_.value_range);
  double span = r[1] - r[0];
  double vs = span != 0 ? vf_.scale / span : 0.0, vo = span != 0 ? (vf_.offset - r[0]) / span : 0.0;
  double data_span = info_.value_range[1] - info_.value_range[0];
  u.value_map = {float(vs), float(vo), float(1e-6 * std::abs(data_span) / vf_.scale), 0};
  auto inv = pool_->atlas_inv();
  auto per_axis = pool_->atlas_slots();
  u.pool_inv = {inv[0], inv[1], inv[2], 0};
  u.pool_slots = {int32_t(per_axis[0]), int32_t(per_axis[1]), int32_t(per_axis[2]), S_};
  // A preview's rays are those of a frame rw x rh with the same camera; the level of detail
  // stays the frame's, so that its requests are the bricks the full-size passes need.
  u.image = {uint32_t(rw), uint32_t(rh), frame_flags(), 2 * pass_counter_};
  u.misc = {uint32_t(layout_.levels()), uint32_t(b_), cfg_.hash_size, uint32_t(cb_)};
  uint32_t half = uint32_t(out_w_) * uint32_t(out_h_);
  u.list = {listed_, list_half_ * half, (list_half_ ^ 1u) * half, (uint32_t(rw) + gpu::RAY_TILE - 1) / gpu::RAY_TILE};
  for (int L = 0; L < layout_.levels(); ++L) {
    const LevelLayout& l = layout_.level(L);
    u.levels[L].dims = {int32_t(l.dims[0]), int32_t(l.dims[1]), int32_t(l.dims[2]), 0};
    u.levels[L].grid = {int32_t(l.grid[0]), int32_t(l.grid[1]), int32_t(l.grid[2]), int32_t(l.offset)};
  }
  std::memcpy(uniforms_.mapped(), &u, sizeof(u));
}

// Before a frame's first pass (and its preview's): from the page table and cell bits the pass
// will read, each tile's range of t where its rays may meet something visible.
void VulkanRenderer::write_tile_ranges(int rw, int rh) {
  tiles_live_ = tiles_empty_ = 0;
  RayCamera rc = ray_camera(cam_, rw, rh, double(p_.width) / p_.height);
  TileBounds tb(rc, int(gpu::RAY_TILE));
  VolumeGeometry geo = volume_geometry(info_.dims, info_.spacing);
  const double inf = std::numeric_limits<double>::infinity();
  if (!ray_bounds_) {
    tb.add_all(-inf, inf);
  } else {
    VisibleScene sc;
    sc.layout = &layout_;
    sc.pages = pages();
    sc.half = geo.half;
    // The t interval of each level, as the shader's level_at picks them (widened for float
    // rounding: a sample near a boundary may take either level).
    int nl = layout_.levels();
    sc.level_t.assign(size_t(nl), {1.0, 0.0});
    double lp = lod_param();
    if (p_.full_res) {
      sc.level_t[0] = {0.0, inf};
    } else if (cam_.projection == Projection::Orthographic) {
      sc.level_t[size_t(std::clamp(lp, 0.0, double(nl - 1)))] = {0.0, inf};
    } else {
      for (int L = 0; L < nl; ++L) {
        double a = L == 0 ? 0.0 : std::ldexp(1.0, L) / lp * (1 - 1e-3);
        double z = L == nl - 1 ? inf : std::ldexp(1.0, L + 1) / lp * (1 + 1e-3);
        sc.level_t[size_t(L)] = {a, z};
      }
    }
    const uint32_t* cw = cells_.as<uint32_t>();
    sc.cells = [&](uint32_t slot, std::vector<uint8_t>& vis) {
      constexpr size_t per_word = 32 / gpu::CELL_BITS;
      const uint32_t* w = cw + size_t(slot) * cwords_;
      for (size_t c = 0; c < ncells_; ++c)
        vis[c] = ((w[c / per_word] >> (gpu::CELL_BITS * (c % per_word))) & gpu::CELL_RADIUS_MAX) == 0;
    };
    sc.cells_per_axis = cb_;
    sc.cell = int(gpu::CELL);
    add_visible(tb, sc);
  }
  // A step to spare either side for the float arithmetic of the shader's sample positions.
  std::vector<float> r = tb.ranges(p_.step * geo.delta);
  std::memcpy(tile_range_.mapped(), r.data(), r.size() * sizeof(float));
  // Tiles whose rays meet something first, the others after: each part gets its dispatch.
  uint32_t* list = tile_list_.as<uint32_t>();
  uint32_t n = 0;
  for (int part = 0; part < 2; ++part)
    for (int y = 0; y < tb.tiles_y(); ++y)
      for (int x = 0; x < tb.tiles_x(); ++x) {
        size_t i = size_t(y) * size_t(tb.tiles_x()) + size_t(x);
        bool live = r[2 * i] <= r[2 * i + 1];
        if (live == (part == 0)) list[n++] = uint32_t(x) | (uint32_t(y) << 16);
        if (part == 0 && live) ++tiles_live_;
      }
  tiles_empty_ = n - tiles_live_;
}

// One submission: clear the hash table and counters, dispatch the pass (a first pass by tile
// lists, a resuming one over the rays the last pass left unfinished), make its writes visible
// to the host. Waits for it.
void VulkanRenderer::record_raycast(uint32_t flags, int rw, int rh) {
  bool fresh = (flags & gpu::FRAME_FRESH) != 0;
  VkPipeline pipe = ctx_.pipelines().get(pipeline_key(flags));
  uint32_t wg = wg_x_ * wg_y_;
  // A first pass runs its tiles from tile_list: those whose rays meet something with the
  // march, the others with a variant that has none (until that variant is compiled, the march
  // takes them too: their rays stop at once).
  bool by_tiles = fresh && wg_x_ == gpu::RAY_TILE && wg_y_ == gpu::RAY_TILE;
  VkPipeline pipe_empty = by_tiles && tiles_empty_ > 0 ? ctx_.pipelines().get_if_ready(pipeline_key(flags | gpu::FRAME_EMPTY)) : VK_NULL_HANDLE;
  uint32_t live_tiles = pipe_empty ? tiles_live_ : tiles_live_ + tiles_empty_;

  ctx_.run_once([&](VkCommandBuffer cb) {
    vkCmdFillBuffer(cb, hash_.get(), 0, VK_WHOLE_SIZE, 0);
    vkCmdFillBuffer(cb, counters_.get(), 0, VK_WHOLE_SIZE, 0);
    vk::memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                       VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_UNIFORM_READ_BIT);
    vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipe);
    vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, playout_, 0, 1, &dset_, 0, nullptr);
    gpu::RaycastPush push{0};
    vkCmdPushConstants(cb, playout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
    if (by_tiles) {
      if (live_tiles > 0) vkCmdDispatch(cb, live_tiles, 1, 1);
      if (pipe_empty) {
        vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipe_empty);
        push.tile_base = tiles_live_;
        vkCmdPushConstants(cb, playout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
        vkCmdDispatch(cb, tiles_empty_, 1, 1);
      }
    } else if (fresh)
      vkCmdDispatch(cb, (uint32_t(rw) + wg_x_ - 1) / wg_x_, (uint32_t(rh) + wg_y_ - 1) / wg_y_, 1);
    else if (listed_ > 0)
      vkCmdDispatch(cb, (listed_ + wg - 1) / wg, 1, 1);
    vk::memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                       VK_ACCESS_HOST_READ_BIT);
  });
}

bool VulkanRenderer::pass(PassStats* stats) {
  if (!frame_started_) throw UsageError("pass() before begin_frame()");
  auto t_total = Clock::now();
  PassStats ps;
  auto pool_lock = pool_->lock();  // held to the end of the pass: no slot it samples is evicted
  pass_counter_ = pool_->next_pass_mark();
  sync_pool();
  auto t_cls = Clock::now();
  if (reset_rays_) {
    // A frame's first pass gives the background classification a moment (most stores are
    // classified within it): a pass over unclassified bricks treats them all as missing, which
    // makes the first image both slow and coarse. Bounded, so a slow source never blocks it.
    std::unique_lock<std::mutex> lk(cls_mu_);
    if (cfg_.classify_wait_ms < 0)
      cls_cv_.wait(lk, [&] { return !cls_running_; });
    else
      cls_cv_.wait_for(lk, std::chrono::milliseconds(cfg_.classify_wait_ms), [&] { return !cls_running_; });
  }
  apply_classifier_results();
  ps.classify_ms += ms_since(t_cls);
  if (!pending_.empty()) {
    // Slots filled in this round are marked past every use mark of the pass that asked for
    // them, so they stay.
    pool_->slots_lru().begin_round(pending_mark_ + 2);
    page_in(std::move(pending_), ps, false);
    pending_.clear();
    check_validation("paging");
  }
  bool preview = preview_next_;
  preview_next_ = false;
  int rw = p_.width, rh = p_.height;
  if (preview) {
    rw = (p_.width + p_.preview - 1) / p_.preview;
    rh = (p_.height + p_.preview - 1) / p_.preview;
  }
  uint32_t flags = frame_flags();
  bool fresh = (flags & gpu::FRAME_FRESH) != 0;
  if (fresh) {
    auto t_b = Clock::now();
    write_tile_ranges(rw, rh);
    ps.bounds_ms = ms_since(t_b);
  }
  write_uniforms(rw, rh);
  auto t_ray = Clock::now();
  record_raycast(flags, rw, rh);
  ps.raycast_ms = ms_since(t_ray);
  reset_rays_ = preview;  // the full-size pass after a preview starts its rays afresh
  rw_ = rw;
  rh_ = rh;
  image_dirty_ = layers_dirty_ = true;
  check_validation("raycast");

  auto t_rb = Clock::now();
  const auto* cnt = counters_.as<gpu::Counters>();
  ps.samples = cnt->samples;
  ps.requests_dropped = cnt->dropped;
  // Rays finished before this pass are not run again, but their colour is final too.
  ps.rays_finished = cnt->finished + (fresh ? 0 : uint64_t(rw) * uint64_t(rh) - listed_);
  listed_ = cnt->unfinished;
  list_half_ ^= 1u;
  bool converged = cnt->unfinished == 0 && !preview;
  std::vector<uint32_t> keys = request_order(hash_.as<uint32_t>(), cfg_.hash_size, layout_.total());
  ps.bricks_requested = keys.size();
  const uint32_t* use = slot_use_.as<uint32_t>();
  uint64_t mark = 2ull * pass_counter_;
  for (uint32_t s = 0; s < pool_->slots(); ++s) {
    if (use[s] >= mark) ++ps.working_set_bricks;
    pool_->slots_lru().touch(s, use[s]);
  }
  // Brick data bytes (what the paper counts), not the buffer pool's corner records.
  ps.working_set_bytes = ps.working_set_bricks * slot_bytes_;
  ps.readback_ms = ms_since(t_rb);

  // The requests are paged in at the start of the next pass, so that this pass's picture is
  // out before its I/O (a cold start's first image no longer waits for the bricks it asked for).
  pending_.clear();
  if (!converged) {
    pending_ = std::move(keys);
    pending_mark_ = mark;
  }
  ps.total_ms = ms_since(t_total);
  if (stats) *stats = ps;
  return converged;
}

void VulkanRenderer::check_validation(const char* where) {
  auto msgs = ctx_.take_messages();
  if (msgs.empty()) return;
  std::string all = msgs[0];
  if (msgs.size() > 1) all += " (and " + std::to_string(msgs.size() - 1) + " more)";
  throw Error(std::string("vulkan ") + where + ": " + all);
}

// Index into the last pass's raster of frame pixel i: the same pixel, or for a preview the
// one whose footprint holds it.
size_t VulkanRenderer::raster_index(size_t i) const {
  if (rw_ == p_.width && rh_ == p_.height) return i;
  size_t x = (i % size_t(p_.width)) * size_t(rw_) / size_t(p_.width);
  size_t y = (i / size_t(p_.width)) * size_t(rh_) / size_t(p_.height);
  return y * size_t(rw_) + x;
}

const ImageRGBA& VulkanRenderer::image() const {
  if (image_dirty_) {
    if (image_.width != p_.width || image_.height != p_.height) image_ = ImageRGBA(p_.width, p_.height);
    const float* c = color_.as<float>();
    if (rw_ == p_.width && rh_ == p_.height) {
      std::memcpy(image_.rgba.data(), c, image_.rgba.size() * sizeof(float));
    } else {
      size_t n = size_t(p_.width) * p_.height;
      for (size_t i = 0; i < n; ++i) std::memcpy(&image_.rgba[4 * i], c + 4 * raster_index(i), 4 * sizeof(float));
    }
    image_dirty_ = false;
  }
  return image_;
}

void VulkanRenderer::fill_layers() const {
  if (!layers_dirty_) return;
  size_t n = size_t(p_.width) * p_.height;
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

const std::vector<float>& VulkanRenderer::depth_layer() const { fill_layers(); return depth_; }
const std::vector<float>& VulkanRenderer::lod_layer() const { fill_layers(); return lod_; }
const std::vector<float>& VulkanRenderer::class_layer() const { fill_layers(); return class_; }

}  // namespace

std::unique_ptr<FrameRenderer> make_vulkan_renderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg) {
  if (!src) throw UsageError("renderer: no brick source");
  return std::make_unique<VulkanRenderer>(std::move(src), cfg);
}

}  // namespace gridleap
