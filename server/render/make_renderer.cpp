// Kept apart from the rest of the frame loop so binaries that never call make_renderer (the
// reference renderer's tests) do not pull in the Vulkan engine.
#include "core/error.h"
#include "render/frame_renderer.h"
#include "render/reference_renderer.h"
#include "render/vulkan_renderer.h"

namespace gridleap {

std::unique_ptr<FrameRenderer> make_renderer(std::shared_ptr<BrickSource> src,
                                             const RendererConfig& cfg) {
  switch (cfg.engine) {
    case Engine::Reference: return make_reference_renderer(std::move(src), cfg);
    case Engine::Vulkan: return make_vulkan_renderer(std::move(src), cfg);
  }
  throw UsageError("engine: unknown");
}

}  // namespace gridleap
