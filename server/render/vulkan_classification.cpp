// Classification of the Vulkan renderer's bricks and cells under its TF (the background pass over
// a store's index: BrickClassifier).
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

void VulkanRenderer::reclassify(const TransferFunction& tf) {
  classifier_.stop();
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
  classifier_.start(
      layout_, [src = src_, b = b_](int L, const Dims3& brick) { return src->brick_range(L, brick, b, int(gpu::GHOST)); },
      cls_);
}

}  // namespace gridleap::vkr
