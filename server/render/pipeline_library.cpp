#include "render/pipeline_library.h"

// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "core/error.h"
#include "gridleap_shared.h"
#include "raycast_buffer_spv.h"
#include "raycast_spv.h"
#include "render/vk_context.h"

namespace gridleap::vk {
namespace {

uint64_t fnv1a(const void* p, size_t n, uint64_t h = 1469598103934665603ull) {
  const auto* b = static_cast<const uint8_t*>(p);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

// Benchmarks of shader variants load SPIR-V from a file instead of the embedded one.
std::vector<uint32_t> spv_override() {
  const char* path = std::getenv("GRIDLEAP_VK_SPV");
  if (!path || !*path) return {};
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(std::string("GRIDLEAP_VK_SPV: cannot open ") + path);
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.empty() || bytes.size() % 4 != 0) throw Error(std::string("GRIDLEAP_VK_SPV: short SPIR-V file ") + path);
  std::vector<uint32_t> words(bytes.size() / 4);
  std::memcpy(words.data(), bytes.data(), bytes.size());
  return words;
}

}  // namespace

std::string pipeline_cache_path(const VkPhysicalDeviceProperties& props, uint64_t shader_hash) {
  if (const char* off = std::getenv("GRIDLEAP_PIPELINE_CACHE"); off && std::string(off) == "0") return {};
  std::filesystem::path base;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) base = x;
  else if (const char* h = std::getenv("HOME"); h && *h) base = std::filesystem::path(h) / ".cache";
  else return {};
  char uuid[2 * VK_UUID_SIZE + 1];
  for (int i = 0; i < int(VK_UUID_SIZE); ++i) std::snprintf(uuid + 2 * i, 3, "%02x", props.pipelineCacheUUID[i]);
  char name[160];
  std::snprintf(name, sizeof(name), "pipelines-%04x-%04x-%08x-%s-%016llx.bin", props.vendorID, props.deviceID,
                props.driverVersion, uuid, static_cast<unsigned long long>(shader_hash));
  return (base / "gridleap" / name).string();
}

VkDescriptorType PipelineLibrary::binding_type(uint32_t b) {
  // The TF is a uniform buffer: CPU drivers (lavapipe) gather uniform loads in straight-line
  // SIMD code but loop lane by lane over storage-buffer loads at divergent addresses
  // (`git show c7eea3b:docs/bench/render.md`: 1.45x per frame). The pool and the texel views are
  // storage texel buffers: lavapipe loads their texels inline, a uniform texel buffer's texelFetch
  // calls a small function, which makes the caller spill around it (5-7% of a frame).
  switch (b) {
    case BIND_FRAME:
    case BIND_TF: return VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
    case BIND_POOL: return VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
    case BIND_POOL_BUFFER:
    case BIND_CELLS_TEX:
    case BIND_PAGES_TEX: return VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER;
    default: return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  }
}

PipelineLibrary::PipelineLibrary(Context& ctx) : ctx_(ctx) {
  VkDevice dev = ctx.device();
  for (int bp = 0; bp < 2; ++bp) {
    std::vector<VkDescriptorSetLayoutBinding> binds;
    for (uint32_t i = 0; i < BINDING_COUNT; ++i) {
      if (i == (bp ? BIND_POOL : BIND_POOL_BUFFER)) continue;
      VkDescriptorSetLayoutBinding b{};
      b.binding = i;
      b.descriptorCount = 1;
      b.stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
      b.descriptorType = binding_type(i);
      binds.push_back(b);
    }
    VkDescriptorSetLayoutCreateInfo dli{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    dli.bindingCount = uint32_t(binds.size());
    dli.pBindings = binds.data();
    VkDescriptorSetLayout dsl = VK_NULL_HANDLE;
    GL_VK(vkCreateDescriptorSetLayout(dev, &dli, nullptr, &dsl));
    dsl_[bp] = UDescriptorSetLayout(dev, dsl);
    VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pli.setLayoutCount = 1;
    pli.pSetLayouts = &dsl;
    VkPushConstantRange pcr{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(gpu::RaycastPush)};
    pli.pushConstantRangeCount = 1;
    pli.pPushConstantRanges = &pcr;
    VkPipelineLayout pl = VK_NULL_HANDLE;
    GL_VK(vkCreatePipelineLayout(dev, &pli, nullptr, &pl));
    playout_[bp] = UPipelineLayout(dev, pl);
  }

  std::vector<uint32_t> over = spv_override();
  uint64_t h = fnv1a(raycast_spv, sizeof(raycast_spv));
  h = fnv1a(raycast_buffer_spv, sizeof(raycast_buffer_spv), h);
  if (!over.empty()) h = fnv1a(over.data(), over.size() * 4, h);
  path_ = pipeline_cache_path(ctx.props(), h);
  std::vector<char> data;
  if (!path_.empty()) {
    std::ifstream f(path_, std::ios::binary);
    if (f) data.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  VkPipelineCacheCreateInfo pci{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
  pci.initialDataSize = data.size();
  pci.pInitialData = data.empty() ? nullptr : data.data();
  VkPipelineCache pc = VK_NULL_HANDLE;
  // A cache the driver rejects (another driver's, or damaged) is dropped, not an error.
  if (vkCreatePipelineCache(dev, &pci, nullptr, &pc) != VK_SUCCESS) {
    pci.initialDataSize = 0;
    pci.pInitialData = nullptr;
    GL_VK(vkCreatePipelineCache(dev, &pci, nullptr, &pc));
  }
  cache_ = DeviceHandle<VkPipelineCache, vkDestroyPipelineCache>(dev, pc);

  for (int bp = 0; bp < 2; ++bp) {
    VkShaderModuleCreateInfo smi{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    smi.codeSize = bp ? sizeof(raycast_buffer_spv) : sizeof(raycast_spv);
    smi.pCode = bp ? raycast_buffer_spv : raycast_spv;
    if (!over.empty()) {
      smi.codeSize = over.size() * 4;
      smi.pCode = over.data();
    }
    VkShaderModule sm = VK_NULL_HANDLE;
    GL_VK(vkCreateShaderModule(dev, &smi, nullptr, &sm));
    modules_[bp] = UShaderModule(dev, sm);
  }
}

PipelineLibrary::~PipelineLibrary() {
  std::vector<std::future<void>> bg;
  {
    std::lock_guard<std::mutex> lk(mu_);
    bg.swap(background_);
  }
  for (auto& f : bg) f.wait();
  save();
}

VkShaderModule PipelineLibrary::module(bool buffer_pool) { return modules_[buffer_pool].get(); }

uint64_t PipelineLibrary::compiled() const {
  std::lock_guard<std::mutex> lk(mu_);
  return compiled_;
}

// One pipeline per combination of specialisation constants, made when first needed: the frame
// flags are one, so code a frame never runs is compiled out. CPU drivers (lavapipe) execute
// both sides of a divergent branch with lanes masked off; the shading gradient alone, run
// masked for every sample of an unshaded frame, cost 2.5x (`git show c7eea3b:docs/bench/render.md`).
VkPipeline PipelineLibrary::get(const PipelineKey& k) {
  {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
      auto it = pipelines_.find(k);
      if (it != pipelines_.end()) return it->second.get();
      if (compiling_.insert(k).second) break;
      cv_.wait(lk);  // another thread compiles it
    }
  }
  // Compiled outside the lock, so that variants compile side by side and a caller of a
  // compiled one never waits.
  VkSpecializationMapEntry entries[6];
  for (uint32_t i = 0; i < 6; ++i) entries[i] = {i, 4 * i, 4};
  VkSpecializationInfo si{6u, entries, sizeof(k.spec), k.spec.data()};
  VkComputePipelineCreateInfo cpi{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  cpi.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  cpi.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  cpi.stage.module = module(k.buffer_pool);
  cpi.stage.pName = "main";
  cpi.stage.pSpecializationInfo = &si;
  cpi.layout = layout(k.buffer_pool);
  VkPipeline pipe = VK_NULL_HANDLE;
  VkResult r = vkCreateComputePipelines(ctx_.device(), cache_.get(), 1, &cpi, nullptr, &pipe);
  std::lock_guard<std::mutex> lk(mu_);
  compiling_.erase(k);
  cv_.notify_all();
  if (r < 0) throw_vk("vkCreateComputePipelines", r);
  ++compiled_;
  return pipelines_.emplace(k, UPipeline(ctx_.device(), pipe)).first->second.get();
}

VkPipeline PipelineLibrary::get_if_ready(const PipelineKey& k) {
  std::lock_guard<std::mutex> lk(mu_);
  auto it = pipelines_.find(k);
  if (it != pipelines_.end()) return it->second.get();
  if (!compiling_.count(k)) background_.push_back(std::async(std::launch::async, [this, k] { get(k); }));
  return VK_NULL_HANDLE;
}

void PipelineLibrary::prefetch(std::vector<PipelineKey> keys) {
  std::lock_guard<std::mutex> lk(mu_);
  background_.push_back(std::async(std::launch::async, [this, keys = std::move(keys)] {
    for (const auto& k : keys) {
      try {
        get(k);
      } catch (const Error&) {
        // A failed background compile surfaces when a frame asks for that pipeline.
      }
    }
  }));
}

void PipelineLibrary::save() {
  if (path_.empty()) return;
  size_t n = 0;
  if (vkGetPipelineCacheData(ctx_.device(), cache_.get(), &n, nullptr) != VK_SUCCESS || n == 0) return;
  std::vector<char> data(n);
  if (vkGetPipelineCacheData(ctx_.device(), cache_.get(), &n, data.data()) != VK_SUCCESS) return;
  std::error_code ec;
  std::filesystem::path p(path_);
  std::filesystem::create_directories(p.parent_path(), ec);
  std::string tmp = path_ + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return;
    f.write(data.data(), std::streamsize(n));
    if (!f) {
      std::filesystem::remove(tmp, ec);
      return;
    }
  }
  std::filesystem::rename(tmp, p, ec);  // atomic: readers see the old or the new cache whole
  if (ec) std::filesystem::remove(tmp, ec);
}

}  // namespace gridleap::vk
