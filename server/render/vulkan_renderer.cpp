#include "render/vulkan_renderer.h"

// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include "render/vulkan_renderer_impl.h"
#include "render/render_params.h"

namespace gridleap {
namespace vkr {

namespace {
// An R32_UINT texel-buffer view of the first `bytes` of buf (MIP and MinIP gather its words).
vk::UBufferView texel_view(VkDevice dev, const vk::Buffer& buf, uint64_t bytes) {
  VkBufferViewCreateInfo bvi{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  bvi.buffer = buf.get();
  bvi.format = VK_FORMAT_R32_UINT;
  bvi.range = bytes;
  VkBufferView bv = VK_NULL_HANDLE;
  GL_VK(vkCreateBufferView(dev, &bvi, nullptr, &bv));
  return vk::UBufferView(dev, bv);
}
}  // namespace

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

  unsigned wg_x = 8, wg_y = 8;
  if (const char* wg = std::getenv("GRIDLEAP_VK_WORKGROUP"); wg && *wg) {
    if (std::sscanf(wg, "%ux%u", &wg_x, &wg_y) != 2 || wg_x * wg_y == 0 || wg_x * wg_y > 1024)
      throw UsageError(std::string("GRIDLEAP_VK_WORKGROUP: '") + wg + "' is not WxH");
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
  buffer_pool_ = DevicePool::resolve_layout(ctx_, spec) == PoolLayout::TexelBuffer;
  pass_ = std::make_unique<RaycastPass>(ctx_, buffer_pool_, wg_x, wg_y, uint32_t(vf_.bytes), uint32_t(layout_.levels()),
                                        uint32_t(b_));
  // The pipeline of the usual frame (perspective, greedy, unshaded) compiles while the pool is
  // committed and the coarsest level loaded: on CPU drivers compiling takes as long as both.
  const uint32_t usual_flags = gpu::FRAME_GREEDY | (cfg.final_only_frames ? gpu::FRAME_FINAL_ONLY : 0u);
  std::future<VkPipeline> usual = std::async(std::launch::async, [this, usual_flags] {
    return ctx_.pipelines().get(pass_->key(usual_flags | gpu::FRAME_FRESH));
  });
  pool_ = DevicePool::shared(ctxp_, spec);
  GL_CHECK(pool_->texel_buffer() == buffer_pool_);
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
  cell_words_ = CellWords(b_, info_.value_range);

  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT |
                                     VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  pages_ = vk::Buffer(ctx_, pt_bytes, storage | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT, true);
  pages_view_ = texel_view(ctx_.device(), pages_, std::min<uint64_t>(pt_bytes, uint64_t(lim.maxTexelBufferElements) * 4));
  texel_views_whole_ = pt_bytes <= uint64_t(lim.maxTexelBufferElements) * 4;
  pt_ = PageTable({pages_.as<uint32_t>(), size_t(layout_.total())}, slots);
  tf_buf_ = vk::Buffer(ctx_, gpu::TF_ENTRIES * 16, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
  std::memset(tf_buf_.mapped(), 0, gpu::TF_ENTRIES * 16);
  slot_use_ = vk::Buffer(ctx_, uint64_t(slots) * 4, storage, true);
  std::memset(slot_use_.mapped(), 0, uint64_t(slots) * 4);
  fs_ = std::make_unique<FrameState>(ctx_, cfg.hash_size);
  const uint64_t cell_bytes = uint64_t(slots) * cell_words_.words() * 4;
  cells_ = vk::Buffer(ctx_, cell_bytes, storage | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT, true);
  std::memset(cells_.mapped(), 0, cell_bytes);  // every cell visible (radius 0) until classified
  cells_view_ = texel_view(ctx_.device(), cells_, std::min<uint64_t>(cell_bytes, uint64_t(lim.maxTexelBufferElements) * 4));
  texel_views_whole_ = texel_views_whole_ && cell_bytes <= uint64_t(lim.maxTexelBufferElements) * 4;

  resize_outputs(1, 1, false);

  load_coarsest();
  cache_seen_ = src_->cache_stats();
  // As many loaders as decode workers; by default four staging buffers' worth of loaded bricks
  // may wait to be taken (apply_loaded uploads them a staging buffer at a time).
  constexpr size_t kReadyStagings = 4;
  size_t max_ready = cfg_.page_ready_max > 0 ? cfg_.page_ready_max : kReadyStagings * pool_->staging_slots();
  pager_ = std::make_unique<Pager>([this](uint32_t i, LoadedBrick& out) { load_brick(i, out, true); }, workers_.size(),
                                   max_ready, cfg_.pager_niceness,
                                   [this](const std::vector<uint32_t>& indices) { fetch_ahead(indices); });
  pager_seen_ = pager_->stats();
  {
    auto lk = pool_->lock();
    claimant_ = pool_->new_claimant();
  }
  usual.get();
  check_validation("initialisation");
  // The passes after a frame's first resume their rays: that variant compiles in the background.
  // So do, after it, the usual first pass's variant for tiles whose rays meet nothing; one
  // compilation at a time, so that the first image does not wait for the CPU.
  ctx_.pipelines().prefetch(
      {pass_->key(usual_flags), pass_->key(gpu::FRAME_GREEDY | gpu::FRAME_FRESH | gpu::FRAME_EMPTY)});
}

VulkanRenderer::~VulkanRenderer() {
  pager_.reset();  // its threads read through this renderer
  classifier_.stop();
  {
    auto lk = pool_->lock();
    pool_->set_claims(claimant_, {});
    for (uint32_t s : pinned_) pool_->slots_lru().unpin(s);
    pass_->drop(pool_->slots_lru());
  }
  vkDeviceWaitIdle(ctx_.device());
}

void VulkanRenderer::resize_outputs(int w, int h, bool layers) {
  if (fs_->resize(w, h, layers)) update_descriptors();
}

void VulkanRenderer::update_descriptors() {
  VkDescriptorBufferInfo bi[BINDING_COUNT]{};
  auto set_buf = [&](uint32_t b, const vk::Buffer& buf) { bi[b] = {buf.get(), 0, VK_WHOLE_SIZE}; };
  fs_->describe(bi);
  set_buf(BIND_PAGES, pages_);
  set_buf(BIND_TF, tf_buf_);
  set_buf(BIND_SLOT_USE, slot_use_);
  set_buf(BIND_CELLS, cells_);
  pass_->bind(bi, pool_->image_info(), pool_->buffer_view(), cells_view_.get(), pages_view_.get());
}

void VulkanRenderer::begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) {
  validate_camera(cam);
  validate_frame_params(p);
  if ((p.modes.mode == Mode::Mip || p.modes.mode == Mode::Minip) && !p.modes.slice && !texel_views_whole_)
    throw UsageError("vulkan: MIP and MinIP read the page table and the cell words as texel buffers, and the " +
                     std::to_string(layout_.total()) + "-brick page table or the pool's cell words exceed the device's " +
                     std::to_string(ctx_.props().limits.maxTexelBufferElements) + " texels; use a larger --brick or a smaller --pool-mb");
  resize_outputs(p.width, p.height, p.layers);
  if (pass_->paused()) {  // a paused pass of the frame before is dropped with it
    auto lk = pool_->lock();
    pass_->drop(pool_->slots_lru());
  }
  cam_ = cam;
  p_ = p;
  std::string key = tf_digest(tf) + classify_key(p.modes);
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
    // The other modes read opacity as the TF gives it (section 8).
    double expo = p.modes.mode == Mode::Dvr && !p.modes.slice ? p.step : 1.0;
    float a = float(1.0 - std::pow(1.0 - std::min(double(e[3]), 1.0), expo));
    uint32_t abits;
    std::memcpy(&abits, &a, 4);
    entry[4 * i] = rgb;
    entry[4 * i + 1] = abits;
    entry[4 * i + 2] = entry[4 * i + 3] = 0;
  }
  frame_started_ = true;
  first_pass_ = true;
  frame_pass_ = 0;
  reset_rays_ = true;
  preview_next_ = p.preview > 1;
  fs_->begin(p.width, p.height, p.layers);
}

bool VulkanRenderer::pass(PassStats* stats) {
  if (!frame_started_) throw UsageError("pass() before begin_frame()");
  if (pass_->paused()) return resume_pass(stats);
  auto t_total = Clock::now();
  pass_cpu0_ = process_cpu_ms();
  PassStats ps;
  // Waiting for bricks is outside the pool's lock: other renderers' passes go on meanwhile.
  auto t_wait = Clock::now();
  wait_for_pager(first_pass_);
  ps.page_wait_ms = ms_since(t_wait);
  first_pass_ = false;
  ++frame_pass_;
  auto pool_lock = pool_->lock();  // held to the end of the pass: no slot it samples is evicted
  pass_counter_ = pool_->next_pass_mark();
  sync_pool();
  auto t_cls = Clock::now();
  if (reset_rays_) {
    // A frame's first pass gives the background classification a moment (most stores are
    // classified within it): a pass over unclassified bricks treats them all as missing, which
    // makes the first image both slow and coarse. Bounded, so a slow source never blocks it.
    classifier_.wait(cfg_.classify_wait_ms);
  }
  pt_.apply(classifier_.take());
  ps.classify_ms += ms_since(t_cls);
  // What the pager loaded since the last pass goes into the pool and the page table. Slots
  // filled now are marked past every use mark of the pass that asked for them, so they stay.
  if (pager_->ready() > 0) pool_->slots_lru().begin_round(pending_mark_ + 2);
  take_loaded(ps);
  check_validation("paging");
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
  RaycastPass::Job pp{pass_->parts(flags, rw, rh, *fs_, bool(control_)), 0, flags, rw, rh, preview};
  auto t_ray = Clock::now();
  PassControl c = pass_->run(pp, *fs_, control_);
  ps.raycast_ms = ms_since(t_ray);
  return end_raycast(c, std::move(pp), ps, t_total, stats);
}

// The pass's tail, once all its pieces have run: the read-back of its counters and requests.
bool VulkanRenderer::finish_pass(const RaycastPass::Job& pp, PassStats& ps, Clock::time_point t_total, PassStats* stats) {
  const int rw = pp.rw, rh = pp.rh;
  const bool preview = pp.preview, fresh = (pp.flags & gpu::FRAME_FRESH) != 0;
  last_raycast_ms_ = ps.raycast_ms;
  reset_rays_ = preview;  // the full-size pass after a preview starts its rays afresh
  fs_->set_raster(rw, rh);
  check_validation("raycast");

  auto t_rb = Clock::now();
  const gpu::Counters& cnt = fs_->counters();
  ps.samples = cnt.samples;
  ps.requests_dropped = cnt.dropped;
  // Rays finished before this pass are not run again, but their colour is final too.
  ps.rays_finished = cnt.finished + (fresh ? 0 : uint64_t(rw) * uint64_t(rh) - fs_->listed());
  fs_->next_list(cnt.unfinished);
  bool converged = cnt.unfinished == 0 && !preview;
  std::vector<uint32_t> keys = request_order(fs_->hash(), cfg_.hash_size, layout_.total());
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

  // The pager loads the requests while the next pass raycasts (section 3.4).
  if (!converged) {
    request_bricks(keys, ps);
    pending_mark_ = mark;
  }
  ps.total_ms = ms_since(t_total);
  ps.cpu_ms = process_cpu_ms() - pass_cpu0_;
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

}  // namespace vkr

std::unique_ptr<FrameRenderer> make_vulkan_renderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg) {
  if (!src) throw UsageError("renderer: no brick source");
  return std::make_unique<vkr::VulkanRenderer>(std::move(src), cfg);
}

}  // namespace gridleap
