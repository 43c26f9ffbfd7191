#pragma once
// The ray-guided Vulkan compute renderer (design reference sections 3 and 5).
#include <memory>

#include "render/frame_renderer.h"

namespace gridleap {

// Throws Error when no Vulkan 1.2 device is usable, the pool cannot hold the coarsest level,
// or the page table exceeds what the device can address; UsageError on bad configuration.
std::unique_ptr<FrameRenderer> make_vulkan_renderer(std::shared_ptr<BrickSource> src,
                                                    const RendererConfig& cfg);

}  // namespace gridleap
