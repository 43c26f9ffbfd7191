// Classification of the Vulkan renderer's bricks and cells under its TF, in the background after a change.
// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include "render/vulkan_renderer_impl.h"

namespace gridleap::vkr {

// What classification depends on besides the TF: the mode's rule (and for MIP and MinIP the
// meaning of the cell bits).
std::string VulkanRenderer::classify_key(const ModeParams& m) {
  if (m.slice) return "|all";
  switch (m.mode) {
    case Mode::Iso: {
      char buf[40];
      std::snprintf(buf, sizeof buf, "|iso %.17g", m.iso.value_or(0));
      return buf;
    }
    case Mode::Mip: return "|mip";
    case Mode::Minip: return "|minip";
    default: return "";
  }
}

// MIP and MinIP: each cell's largest (smallest) normalised value, rounded up (down) to one of
// CELL_RADIUS_MAX - 1 steps of the brick's span of such values (the slot's last word), so that
// the shader leaps a cell, or the whole brick, that cannot change a ray's extreme. The end value
// (MIP 0, MinIP CELL_RADIUS_MAX) marks a cell the TF makes invisible under the mode's rule
// (Classify::Rule::Max, Min), which every ray leaps. Layout: gridleap_shared.h.
void VulkanRenderer::write_cell_extremes(uint32_t slot, uint32_t* w) {
  const uint16_t* q = pool_->cells_q(slot);
  double step = q_scale_ > 0 ? 1.0 / q_scale_ : 0.0;
  const bool mip = cls_mode_ == Mode::Mip;
  const uint32_t top = gpu::CELL_RADIUS_MAX;
  std::vector<double> s(ncells_, -1.0);  // the visible cells' extremes, -1 for invisible ones
  double lo = 1.0, hi = 0.0;
  for (size_t c = 0; c < ncells_; ++c) {
    // The range of what a sample in the cell reads: an extreme needs no slack.
    double vlo = q_min_ + q[kCellRangeValues * c + 2] * step, vhi = q_min_ + q[kCellRangeValues * c + 3] * step;
    if (!cls_.visible(vlo, vhi)) continue;
    s[c] = cls_.normalised(mip ? vhi : vlo);
    lo = std::min(lo, s[c]);
    hi = std::max(hi, s[c]);
  }
  if (lo > hi) lo = hi = mip ? 0.0 : 1.0;  // no visible cell
  // 16-bit unorms, widened outwards: the bounds the shader reads.
  uint32_t lo16 = uint32_t(std::clamp(std::floor(lo * 65535.0 + 1e-9), 0.0, 65535.0));
  uint32_t hi16 = uint32_t(std::clamp(std::ceil(hi * 65535.0 - 1e-9), 0.0, 65535.0));
  w[cwords_ - 1] = lo16 | (hi16 << 16);
  const double qlo = lo16 / 65535.0, qspan = (hi16 - lo16) / 65535.0, steps = double(top - 1);
  constexpr size_t per_word = 32 / gpu::CELL_BITS;
  for (size_t c = 0; c < ncells_; ++c) {
    uint32_t e = mip ? 0u : top;
    if (s[c] >= 0) {
      // Exact steps stay; the shader's float s may pass the bound by a rounding error, which
      // moves an extreme by as much.
      // Steps on a square (gridleap_shared.h): the smallest MIP q, the largest MinIP q, whose
      // bound holds the extreme.
      double u = qspan > 0 ? std::clamp((s[c] - qlo) / qspan, 0.0, 1.0) : 0.0;
      double x = (mip ? 1.0 - std::sqrt(1.0 - u) : std::sqrt(u)) * steps;
      e = mip ? 1u + uint32_t(std::clamp(std::ceil(x - 1e-9), 0.0, steps))
              : uint32_t(std::clamp(std::floor(x + 1e-9), 0.0, steps));
    }
    w[c / per_word] |= e << (gpu::CELL_BITS * (c % per_word));
  }
}

void VulkanRenderer::write_cell_bits(uint32_t slot) {
  uint32_t* w = cells_.as<uint32_t>() + size_t(slot) * cwords_;
  std::fill(w, w + cwords_, 0u);
  if (!have_tf_) return;  // radius 0: every cell visible
  if (cls_mode_ == Mode::Mip || cls_mode_ == Mode::Minip) return write_cell_extremes(slot, w);
  const uint16_t* q = pool_->cells_q(slot);
  double step = q_scale_ > 0 ? 1.0 / q_scale_ : 0.0;
  std::vector<uint8_t> vis(ncells_);
  for (size_t c = 0; c < ncells_; ++c) vis[c] = cls_.visible(q_min_ + q[kCellRangeValues * c] * step, q_min_ + q[kCellRangeValues * c + 1] * step);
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
  const ModeParams& md = p_.modes;
  cls_mode_ = md.slice ? Mode::Dvr : md.mode;
  cls_.set_rule(md.slice                   ? Classify::Rule::All
                : md.mode == Mode::Mip   ? Classify::Rule::Max
                : md.mode == Mode::Minip ? Classify::Rule::Min
                : md.mode == Mode::Iso   ? Classify::Rule::Iso
                                         : Classify::Rule::Opacity,
                md.iso.value_or(0));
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
    for (const auto& [i, rg] : learned())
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

}  // namespace gridleap::vkr
