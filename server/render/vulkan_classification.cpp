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

void VulkanRenderer::write_cell_bits(uint32_t slot) {
  cell_words_.write(pool_->cells_q(slot), tf_classify(), cls_mode_, cells_.as<uint32_t>() + size_t(slot) * cell_words_.words());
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
  load_cls_.store(std::make_shared<const Classify>(cls_));

  // Bricks in the pool and those read before are classified here from their known ranges
  // (bounded by what was loaded); everything else becomes missing until the background pass or
  // a request classifies it. Slots are never released: other renderers may use them.
  {
    auto lk = pool_->lock();
    std::vector<uint32_t> occupied = pt_.reset(pool_->slot_view(), cls_, learned());
    // Each slot's cell radii are a small distance transform: spread over the workers.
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
            uint32_t w = c.empty((*r)[0], (*r)[1]) ? gpu::PT_EMPTY : PageTable::kMissingNonempty;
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
  pt_.apply(res);
}

}  // namespace gridleap::vkr
