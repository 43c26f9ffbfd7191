#pragma once
// The raycast pipelines of one device, compiled once per process and shared by every renderer
// on it, through a VkPipelineCache that is kept on disk between processes (under
// $XDG_CACHE_HOME/gridleap, keyed by the driver and the shaders' hash). CPU drivers take
// seconds per pipeline: without this, every session and batch frame paid them again.
#include <vulkan/vulkan.h>

#include <array>
#include <condition_variable>
#include <cstdint>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "render/vk_objects.h"

namespace gridleap::vk {

class Context;

// Which shader and which specialisation constants (shaders/raycast*.comp: workgroup x, y, voxel
// bytes, FRAME_* flags, level count, brick edge).
struct PipelineKey {
  bool buffer_pool = false;  // raycast_buffer.comp (texel-buffer pool) or raycast.comp (atlas)
  std::array<uint32_t, 6> spec{};
  auto operator<=>(const PipelineKey&) const = default;
};

class PipelineLibrary {
 public:
  explicit PipelineLibrary(Context& ctx);
  ~PipelineLibrary();  // waits for background compilations, then saves the cache
  PipelineLibrary(const PipelineLibrary&) = delete;
  PipelineLibrary& operator=(const PipelineLibrary&) = delete;

  // One descriptor set layout and pipeline layout per pool layout (the bindings of
  // shaders/gridleap_shared.h; the other pool binding is left out).
  VkDescriptorSetLayout set_layout(bool buffer_pool) const { return dsl_[buffer_pool].get(); }
  VkPipelineLayout layout(bool buffer_pool) const { return playout_[buffer_pool].get(); }
  static VkDescriptorType binding_type(uint32_t binding);

  // The pipeline, compiled now if no one has (another thread compiling it is waited for).
  VkPipeline get(const PipelineKey& k);
  // The pipeline if compiled, else null, its compilation started in the background.
  VkPipeline get_if_ready(const PipelineKey& k);
  // Starts compiling in the background, one after another (so a first image never waits for
  // a CPU busy with variants it does not need yet).
  void prefetch(std::vector<PipelineKey> keys);

  // Writes the cache file now (also done at destruction). Failures are ignored: a cache is an
  // optimisation, and a read-only home must not break rendering.
  void save();
  const std::string& cache_path() const { return path_; }
  uint64_t compiled() const;  // pipelines this process compiled (not found in memory)

 private:
  VkShaderModule module(bool buffer_pool);
  Context& ctx_;
  std::string path_;
  UShaderModule modules_[2];
  UDescriptorSetLayout dsl_[2];
  UPipelineLayout playout_[2];
  DeviceHandle<VkPipelineCache, vkDestroyPipelineCache> cache_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<PipelineKey, UPipeline> pipelines_;
  std::set<PipelineKey> compiling_;
  std::vector<std::future<void>> background_;
  uint64_t compiled_ = 0;
};

// Where the pipeline cache of a device lives: $XDG_CACHE_HOME (or ~/.cache)/gridleap/
// pipelines-<vendor>-<device>-<driver>-<cache uuid>-<shader hash>.bin; empty when neither
// variable is set or GRIDLEAP_PIPELINE_CACHE=0.
std::string pipeline_cache_path(const VkPhysicalDeviceProperties& props, uint64_t shader_hash);

}  // namespace gridleap::vk
