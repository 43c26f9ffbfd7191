// Kept apart from the rest of the frame loop so binaries that never call make_renderer (the
// reference renderer's tests) link without the Vulkan engine.
#include "core/error.h"
#include "render/frame_renderer.h"
#include "render/reference_renderer.h"

#if __has_include("render/vulkan_renderer.h")
#include "render/vulkan_renderer.h"
#define GRIDLEAP_HAVE_VULKAN_RENDERER 1
#endif

namespace gridleap {

std::unique_ptr<FrameRenderer> make_renderer(std::shared_ptr<BrickSource> src,
                                             const RendererConfig& cfg) {
  switch (cfg.engine) {
    case Engine::Reference: return make_reference_renderer(std::move(src), cfg);
    case Engine::Vulkan:
#ifdef GRIDLEAP_HAVE_VULKAN_RENDERER
      return make_vulkan_renderer(std::move(src), cfg);
#else
      throw Error("vulkan engine not built");
#endif
  }
  throw UsageError("engine: unknown");
}

}  // namespace gridleap
