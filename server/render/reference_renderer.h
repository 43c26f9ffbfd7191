#pragma once
// The CPU reference renderer: the rendering model written out plainly, in double, every level a
// sample asks for (section 12) read whole. It converges in one pass and is the oracle the tests
// compare the Vulkan renderer against.
#include <memory>

#include "render/frame_renderer.h"

namespace gridleap {

// Reads the levels of `src` through read_brick (render bricks of edge cfg.brick with 2 ghost voxels,
// so trilinear samples and central differences never leave the brick a sample falls in). Only
// bricks that rays reach are read; they stay in an LRU cache bounded by cfg.pool_mb across
// frames. Rows are spread over cfg.threads workers.
std::unique_ptr<FrameRenderer> make_reference_renderer(std::shared_ptr<BrickSource> src,
                                                       const RendererConfig& cfg);

}  // namespace gridleap
