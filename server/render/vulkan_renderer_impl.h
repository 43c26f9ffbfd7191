#pragma once
// The Vulkan renderer's class: it holds the parts (vk::Context, DevicePool, PageTable in
// page_table.h, Pager, FrameState in frame_state.h, the classifier's Classify, CellWords in
// cell_words.h and BrickClassifier in brick_classifier.h, RaycastPass in raycast_pass.h) and
// runs a frame through them. Its member functions live in files by job: vulkan_renderer.cpp
// (making the parts, begin_frame, pass and its read-back of requests), vulkan_pager.cpp (paging
// through the shared DevicePool into the page table), vulkan_classification.cpp (TF
// classification of bricks and cells), vulkan_frame_setup.cpp (uniforms and the rays' tile
// ranges), vulkan_raycast.cpp (a paused pass taken up again, and how a pass ended). Internal to
// server/render; docs/architecture.md draws the parts.
#include "render/vulkan_renderer.h"

#include <vulkan/vulkan.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <unordered_map>
#include <functional>
#include <future>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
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
#include "render/brick_classifier.h"
#include "render/brick_data.h"
#include "render/brick_pool.h"
#include "render/device_pool.h"
#include "render/cell_words.h"
#include "render/classify.h"
#include "render/frame_state.h"
#include "render/page_table.h"
#include "render/pager.h"
#include "render/pipeline_library.h"
#include "render/ray_bounds.h"
#include "render/raycast_pass.h"
#include "render/request_order.h"
#include "render/vk_context.h"

namespace gridleap::vkr {

using Clock = std::chrono::steady_clock;
inline double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

class VulkanRenderer final : public FrameRenderer {
 public:
  VulkanRenderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg);
  ~VulkanRenderer() override;

  void begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) override;
  bool pass(PassStats* stats) override;
  const ImageRGBA& image() const override { return fs_->image(); }
  const std::vector<float>& depth_layer() const override { return fs_->depth_layer(); }
  const std::vector<float>& lod_layer() const override { return fs_->lod_layer(); }
  const std::vector<float>& class_layer() const override { return fs_->class_layer(); }
  const BrickSource& source() const override { return *src_; }
  void set_control(std::function<PassControl()> hook) override { control_ = std::move(hook); }
  std::vector<uint8_t> rgb8(const float background[3]) const override { return fs_->rgb8(background); }
  PoolUse pool_use() const override {
    return {pool_.get(), uint64_t(pool_->slots()) * pool_->slot_bytes(), uint64_t(pool_->resident()) * pool_->slot_bytes()};
  }
  // A paused pass goes on at once; otherwise a pass now must have new bricks to show.
  bool refine_ready() const override { return pass_->paused() || !pager_ || pager_->ready() > 0 || pager_->idle(); }

 private:
  void resize_outputs(int w, int h, bool layers);
  void update_descriptors();  // after FrameState::resize made its buffers anew
  void load_coarsest();
  // Loads bricks (page indices) at once on the workers and applies them (the coarsest level).
  // Under the pool's lock.
  void page_in(std::vector<uint32_t> indices, PassStats& ps, bool pin);
  // Of the requested bricks, those that must be read: the others are mapped from the pool or
  // classified empty from known ranges on the way. Under the pool's lock.
  std::vector<uint32_t> to_load(const std::vector<uint32_t>& indices, PassStats& ps, bool pin);
  // may_drop: a brick empty under the TF of the moment keeps only its range (loaded.h).
  void load_brick(uint32_t index, LoadedBrick& out, bool may_drop) const;
  // Tells the source that these bricks load next (a remote one fetches them together).
  void fetch_ahead(const std::vector<uint32_t>& indices) const;
  // Puts loaded bricks into the pool (through staging) and the page table, classified under the
  // current TF. Under the pool's lock.
  void apply_loaded(std::vector<LoadedBrick>& bricks, PassStats& ps, bool pin);
  void wait_for_pager(bool first_pass);
  void take_loaded(PassStats& ps);
  void request_bricks(const std::vector<uint32_t>& keys, PassStats& ps);
  // Tells the pool which bricks this renderer's pager is loading. Under the pool's lock.
  void update_claims();
  // Cache and pager figures since the last pass go to this one.
  void account_loading(PassStats& ps);
  // Brings this renderer's page table up to date with the shared pool (PageTable::sync) and
  // writes the cell bits of the slots it maps anew. Under the pool's lock, before every pass.
  void sync_pool();
  // Points page-table entry i at slot s (or marks it empty under the TF); whether s maps i.
  bool map_slot(uint32_t s, uint32_t i);
  const Classify* tf_classify() const { return have_tf_ ? &cls_ : nullptr; }
  void reclassify(const TransferFunction& tf);  // under p_'s mode
  static std::string classify_key(const ModeParams& m);
  void write_cell_bits(uint32_t slot);
  void check_validation(const char* where);
  void write_uniforms(int rw, int rh);
  void write_tile_ranges(int rw, int rh);
  uint32_t frame_flags() const;
  // Rendering model sections 8-11 (vulkan_frame_setup.cpp): the mode's frame flags, the view's
  // world height (a slice's when it is one), and the ModeUniforms.
  uint32_t mode_flags() const;
  double view_height() const;
  void write_mode_uniforms(gpu::ModeFrame& mf) const;
  // A pass the control hook paused goes on with its remaining pieces (vulkan_raycast.cpp).
  bool resume_pass(PassStats* stats);
  // After RaycastPass::run: a stopped pass is dropped, a yielded one kept by the pass (its slots
  // pinned), a whole one read back.
  bool end_raycast(PassControl c, RaycastPass::Job pp, PassStats& ps, Clock::time_point t_total, PassStats* stats);
  bool finish_pass(const RaycastPass::Job& pp, PassStats& ps, Clock::time_point t_total, PassStats* stats);
  // Ranges of this source's bricks read so far (the pool's, shared). Under the pool's lock.
  std::unordered_map<uint32_t, std::array<float, 2>>& learned() const { return pool_->learned(source_id_); }

  std::shared_ptr<BrickSource> src_;
  RendererConfig cfg_;
  SourceInfo info_;
  VoxelFormat vf_;
  PageLayout layout_;
  int b_ = 32, S_ = 36;
  size_t slot_voxels_ = 0, slot_bytes_ = 0;  // a render brick's voxels and data bytes
  size_t dev_slot_bytes_ = 0;  // bytes of a pool slot on the device: slot_bytes_, or 4x for the corner buffer

  std::shared_ptr<vk::Context> ctxp_;  // the process's context for the device (Context::shared)
  vk::Context& ctx_;
  bool buffer_pool_ = false;  // pool in a texel buffer of corner records (manual trilinear) instead of the atlas
  std::shared_ptr<DevicePool> pool_;  // shared with every renderer of the process that fits it
  uint32_t source_id_ = 0;            // this source in the pool's keys
  uint32_t claimant_ = 0;             // this renderer in the pool's claims of bricks being loaded
  PageTable pt_;                      // over pages_: this renderer's words and the slots they map
  std::vector<uint32_t> pinned_;      // slots this renderer pinned (its coarsest level)
  vk::Buffer pages_, tf_buf_, slot_use_;
  std::unique_ptr<FrameState> fs_;  // the frame's buffers and what a pass leaves for the next
  bool ray_bounds_ = true;      // GRIDLEAP_VK_RAY_BOUNDS=0: every tile's range is everything (benchmarks)
  std::unique_ptr<RaycastPass> pass_;  // the raycast's descriptor set and dispatches, a paused pass

  // Cells (shaders' CELL): per axis, per slot, the GPU's bits (the pool keeps their ranges).
  CellWords cell_words_{32, {0.0, 1.0}};  // the words of a slot's cells (made for b_ and the source's range)
  vk::Buffer cells_;
  vk::UBufferView cells_view_;  // cells_ as a texel buffer (BIND_CELLS_TEX)
  vk::UBufferView pages_view_;  // pages_ as a texel buffer (BIND_PAGES_TEX)
  bool texel_views_whole_ = true;  // both cover every word (MIP and MinIP frames need that)
  ThreadPool workers_;

  // Frame state.
  Camera cam_;
  FrameParams p_;
  Classify cls_;
  Mode cls_mode_ = Mode::Dvr;  // the mode cls_ and the cell bits were made for (slices: Dvr, bits all 0)
  bool have_tf_ = false;
  // cls_ as the pager's threads see it: a copy made when the TF changes, so loads that find a
  // brick empty give back its memory at once instead of holding a place among the ready ones.
  std::atomic<std::shared_ptr<const Classify>> load_cls_;
  std::string tf_key_;
  bool frame_started_ = false;
  bool reset_rays_ = true;
  std::unique_ptr<Pager> pager_;   // loads what passes ask for while later passes raycast
  uint64_t pending_mark_ = 0;      // use mark of the last pass that asked for bricks
  bool first_pass_ = true;         // the next pass is its frame's first
  std::unordered_map<uint32_t, size_t> request_rank_;  // brick -> its place in the last request
  int frame_pass_ = 0;             // passes of this frame begun so far (max_passes: the last is progressive)
  double last_raycast_ms_ = 0;
  double pass_cpu0_ = 0;           // process_cpu_ms() when the pass in progress began
  std::function<PassControl()> control_;  // set_control: asked between the pieces of a pass
  CacheStats cache_seen_;          // the source's and the pager's figures at the last pass
  PagerStats pager_seen_;
  uint32_t pass_counter_ = 0;
  bool preview_next_ = false;   // the frame's next pass is its preview

  BrickClassifier classifier_;  // the background pass over known ranges after a TF change (section 3.3)
};

}  // namespace gridleap::vkr
