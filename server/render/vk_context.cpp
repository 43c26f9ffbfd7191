#include "render/vk_context.h"

// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <utility>

#include "render/pipeline_library.h"

namespace gridleap::vk {

const char* result_name(VkResult r) {
  switch (r) {
    case VK_SUCCESS: return "VK_SUCCESS";
    case VK_NOT_READY: return "VK_NOT_READY";
    case VK_TIMEOUT: return "VK_TIMEOUT";
    case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
    case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
    case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
    case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
    case VK_ERROR_MEMORY_MAP_FAILED: return "VK_ERROR_MEMORY_MAP_FAILED";
    case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
    case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
    case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
    case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER";
    case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
    case VK_ERROR_FORMAT_NOT_SUPPORTED: return "VK_ERROR_FORMAT_NOT_SUPPORTED";
    case VK_ERROR_OUT_OF_POOL_MEMORY: return "VK_ERROR_OUT_OF_POOL_MEMORY";
    default: return "VkResult error";
  }
}

void throw_vk(const char* what, VkResult r) {
  std::string call(what);
  auto p = call.find('(');
  if (p != std::string::npos) call = call.substr(0, p);
  throw Error("vulkan: " + call + " failed: " + result_name(r) + " (" + std::to_string(int(r)) + ")");
}

namespace {

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data,
                                              void* user) {
  auto* ctx = static_cast<Context*>(user);
  std::string sev = (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning";
  ctx->add_message("validation " + sev + ": " + (data && data->pMessage ? data->pMessage : "?"));
  return VK_FALSE;
}

int type_rank(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

}  // namespace

int choose_device(const std::vector<VkPhysicalDeviceProperties>& props, int requested) {
  if (requested < 0) {
    if (const char* env = std::getenv("GRIDLEAP_DEVICE"); env && *env) {
      char* end = nullptr;
      long v = std::strtol(env, &end, 10);
      if (*end != '\0' || v < 0) throw UsageError(std::string("GRIDLEAP_DEVICE: '") + env + "' is not a device index");
      requested = int(v);
    }
  }
  if (props.empty()) throw Error("vulkan: no physical device found");
  if (requested >= 0) {
    if (requested >= int(props.size()))
      throw UsageError("device " + std::to_string(requested) + ": only " + std::to_string(props.size()) +
                       " Vulkan device(s) present");
    if (props[requested].apiVersion < VK_API_VERSION_1_2)
      throw Error(std::string("vulkan: device ") + props[requested].deviceName + " lacks Vulkan 1.2");
    return requested;
  }
  int best = -1;
  for (int i = 0; i < int(props.size()); ++i) {
    if (props[i].apiVersion < VK_API_VERSION_1_2) continue;
    if (best < 0 || type_rank(props[i].deviceType) < type_rank(props[best].deviceType)) best = i;
  }
  if (best < 0) throw Error("vulkan: no device supports Vulkan 1.2");
  return best;
}

Context::Context(bool validation, int device_index) : validation_(validation) {
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "gridleap";
  app.apiVersion = VK_API_VERSION_1_2;
  std::vector<const char*> layers, exts;
  if (validation) {
    uint32_t n = 0;
    vkEnumerateInstanceLayerProperties(&n, nullptr);
    std::vector<VkLayerProperties> lp(n);
    vkEnumerateInstanceLayerProperties(&n, lp.data());
    bool found = std::any_of(lp.begin(), lp.end(), [](const VkLayerProperties& l) {
      return std::strcmp(l.layerName, "VK_LAYER_KHRONOS_validation") == 0;
    });
    if (!found) throw Error("vulkan: validation requested but VK_LAYER_KHRONOS_validation is not installed");
    layers.push_back("VK_LAYER_KHRONOS_validation");
    exts.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkDebugUtilsMessengerCreateInfoEXT mci{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT |
                    VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT;
  mci.pfnUserCallback = debug_callback;
  mci.pUserData = this;
  VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ici.pApplicationInfo = &app;
  ici.enabledLayerCount = uint32_t(layers.size());
  ici.ppEnabledLayerNames = layers.data();
  ici.enabledExtensionCount = uint32_t(exts.size());
  ici.ppEnabledExtensionNames = exts.data();
  if (validation) ici.pNext = &mci;  // also covers instance creation and destruction
  GL_VK(vkCreateInstance(&ici, nullptr, &instance_));
  try {
    if (validation) {
      auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
          vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
      if (!create) throw Error("vulkan: vkCreateDebugUtilsMessengerEXT unavailable");
      GL_VK(create(instance_, &mci, nullptr, &messenger_));
    }
    uint32_t n = 0;
    GL_VK(vkEnumeratePhysicalDevices(instance_, &n, nullptr));
    std::vector<VkPhysicalDevice> devs(n);
    GL_VK(vkEnumeratePhysicalDevices(instance_, &n, devs.data()));
    std::vector<VkPhysicalDeviceProperties> props(n);
    for (uint32_t i = 0; i < n; ++i) vkGetPhysicalDeviceProperties(devs[i], &props[i]);
    int idx = choose_device(props, device_index);
    phys_ = devs[idx];
    props_ = props[idx];
    choice_ = {idx, props_.deviceName, props_.deviceType};
    vkGetPhysicalDeviceMemoryProperties(phys_, &mem_props_);

    VkPhysicalDeviceSubgroupProperties sg{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &sg;
    vkGetPhysicalDeviceProperties2(phys_, &p2);
    if (!(sg.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) ||
        !(sg.supportedOperations & VK_SUBGROUP_FEATURE_ARITHMETIC_BIT))
      throw Error(std::string("vulkan: device ") + props_.deviceName + " lacks subgroup arithmetic in compute");

    uint32_t nq = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(phys_, &nq, nullptr);
    std::vector<VkQueueFamilyProperties> qf(nq);
    vkGetPhysicalDeviceQueueFamilyProperties(phys_, &nq, qf.data());
    int fam = -1;
    for (uint32_t i = 0; i < nq; ++i)
      if (qf[i].queueFlags & VK_QUEUE_COMPUTE_BIT) {
        fam = int(i);
        break;
      }
    if (fam < 0) throw Error(std::string("vulkan: device ") + props_.deviceName + " has no compute queue");
    family_ = uint32_t(fam);
    float prio = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = family_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &prio;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    GL_VK(vkCreateDevice(phys_, &dci, nullptr, &device_));
    vkGetDeviceQueue(device_, family_, 0, &queue_);

    VkCommandPoolCreateInfo cpi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    cpi.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    cpi.queueFamilyIndex = family_;
    GL_VK(vkCreateCommandPool(device_, &cpi, nullptr, &cmd_pool_));
    VkCommandBufferAllocateInfo cai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    cai.commandPool = cmd_pool_;
    cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    cai.commandBufferCount = 1;
    GL_VK(vkAllocateCommandBuffers(device_, &cai, &cmd_));
    GL_VK(vkAllocateCommandBuffers(device_, &cai, &upload_cmd_));
    VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    GL_VK(vkCreateFence(device_, &fci, nullptr, &fence_));
    GL_VK(vkCreateFence(device_, &fci, nullptr, &upload_fence_));
    pipelines_ = std::make_unique<PipelineLibrary>(*this);
  } catch (...) {
    release();
    throw;
  }
}

Context::~Context() { release(); }

void Context::release() {
  pipelines_.reset();  // waits for its compilations and saves the cache while the device lives
  if (device_) {
    vkDeviceWaitIdle(device_);
    if (fence_) vkDestroyFence(device_, fence_, nullptr);
    if (upload_fence_) vkDestroyFence(device_, upload_fence_, nullptr);
    if (cmd_pool_) vkDestroyCommandPool(device_, cmd_pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (messenger_) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy) destroy(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
  device_ = VK_NULL_HANDLE;
  fence_ = VK_NULL_HANDLE;
  upload_fence_ = VK_NULL_HANDLE;
  cmd_pool_ = VK_NULL_HANDLE;
  messenger_ = VK_NULL_HANDLE;
  instance_ = VK_NULL_HANDLE;
}

namespace {

// The process's contexts. Held weakly: a context lives while a renderer uses it, and a process
// that renders again later makes a new one (its pipelines come back from the disk cache).
struct ContextRegistry {
  std::mutex mu;
  std::map<std::pair<bool, int>, std::weak_ptr<Context>> contexts;
};
ContextRegistry g_contexts;

}  // namespace

std::shared_ptr<Context> Context::shared(bool validation, int device_index) {
  std::lock_guard<std::mutex> lk(g_contexts.mu);
  auto& w = g_contexts.contexts[{validation, device_index}];
  if (auto c = w.lock()) return c;
  auto c = std::make_shared<Context>(validation, device_index);
  w = c;
  return c;
}

uint32_t Context::memory_type(uint32_t bits, VkMemoryPropertyFlags required,
                              VkMemoryPropertyFlags preferred) const {
  int fallback = -1;
  for (uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
    if (!(bits & (1u << i))) continue;
    VkMemoryPropertyFlags f = mem_props_.memoryTypes[i].propertyFlags;
    if ((f & required) != required) continue;
    if ((f & preferred) == preferred) return i;
    if (fallback < 0) fallback = int(i);
  }
  if (fallback < 0) throw Error("vulkan: no suitable memory type");
  return uint32_t(fallback);
}

std::vector<std::string> Context::take_messages() {
  std::lock_guard<std::mutex> lk(msg_mu_);
  return std::exchange(messages_, {});
}

void Context::add_message(std::string m) {
  std::lock_guard<std::mutex> lk(msg_mu_);
  messages_.push_back(std::move(m));
}

void Context::begin(VkCommandBuffer cb) {
  GL_VK(vkResetCommandBuffer(cb, 0));
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  GL_VK(vkBeginCommandBuffer(cb, &bi));
}

void Context::submit(VkCommandBuffer cb, VkFence fence) {
  GL_VK(vkEndCommandBuffer(cb));
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cb;
  GL_VK(vkResetFences(device_, 1, &fence));
  GL_VK(vkQueueSubmit(queue_, 1, &si, fence));
}

void Context::wait(VkFence fence, const char* what) {
  VkResult r = vkWaitForFences(device_, 1, &fence, VK_TRUE, 600ull * 1000 * 1000 * 1000);
  if (r == VK_TIMEOUT) throw Error(std::string("vulkan: ") + what + " did not finish within 600 s");
  if (r < 0) throw_vk("vkWaitForFences", r);
}

VkCommandBuffer Context::begin_commands() {
  begin(cmd_);
  return cmd_;
}

void Context::submit_and_wait(VkCommandBuffer cb) {
  submit(cb, fence_);
  wait(fence_, "a submission");
}

uint64_t Context::uploads_completed() {
  std::lock_guard<std::mutex> lk(submit_mu_);
  if (upload_pending_) {
    VkResult r = vkGetFenceStatus(device_, upload_fence_);
    if (r < 0) throw_vk("vkGetFenceStatus", r);
    if (r == VK_SUCCESS) upload_pending_ = false;
  }
  return upload_pending_ ? uploads_submitted_ - 1 : uploads_submitted_;
}

void Context::wait_upload_locked() {
  if (!upload_pending_) return;
  wait(upload_fence_, "an upload");
  upload_pending_ = false;
}

void memory_barrier(VkCommandBuffer cb, VkPipelineStageFlags src, VkAccessFlags src_access,
                    VkPipelineStageFlags dst, VkAccessFlags dst_access) {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = src_access;
  mb.dstAccessMask = dst_access;
  vkCmdPipelineBarrier(cb, src, dst, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

namespace {
// Memory of type `type` for an object with requirements req, owned by the returned handle.
UMemory allocate(const Context& ctx, const VkMemoryRequirements& req, uint32_t type) {
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = type;
  VkDeviceMemory m = VK_NULL_HANDLE;
  GL_VK(vkAllocateMemory(ctx.device(), &mai, nullptr, &m));
  return UMemory(ctx.device(), m);
}
}  // namespace

Buffer::Buffer(const Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible)
    : size_(size) {
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.size = std::max<VkDeviceSize>(size, 16);
  bci.usage = usage;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkBuffer b = VK_NULL_HANDLE;
  GL_VK(vkCreateBuffer(ctx.device(), &bci, nullptr, &b));
  buf_ = UBuffer(ctx.device(), b);
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(ctx.device(), b, &req);
  // Host-visible buffers prefer device-local too (UMA, resizable BAR, lavapipe) and cached
  // memory, since the host reads most of them back.
  mem_ = allocate(ctx, req,
                  host_visible ? ctx.memory_type(req.memoryTypeBits,
                                                 VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT,
                                                 VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT)
                               : ctx.memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0));
  GL_VK(vkBindBufferMemory(ctx.device(), b, mem_.get(), 0));
  if (host_visible) GL_VK(vkMapMemory(ctx.device(), mem_.get(), 0, VK_WHOLE_SIZE, 0, &mapped_));
}

Image3D::Image3D(const Context& ctx, VkFormat format, uint32_t w, uint32_t h, uint32_t d) {
  VkImageCreateInfo ici{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
  ici.imageType = VK_IMAGE_TYPE_3D;
  ici.format = format;
  ici.extent = {w, h, d};
  ici.mipLevels = 1;
  ici.arrayLayers = 1;
  ici.samples = VK_SAMPLE_COUNT_1_BIT;
  ici.tiling = VK_IMAGE_TILING_OPTIMAL;
  ici.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  ici.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  ici.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  VkImage img = VK_NULL_HANDLE;
  GL_VK(vkCreateImage(ctx.device(), &ici, nullptr, &img));
  img_ = UImage(ctx.device(), img);
  VkMemoryRequirements req;
  vkGetImageMemoryRequirements(ctx.device(), img, &req);
  mem_ = allocate(ctx, req, ctx.memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0));
  GL_VK(vkBindImageMemory(ctx.device(), img, mem_.get(), 0));
  VkImageViewCreateInfo vci{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  vci.image = img;
  vci.viewType = VK_IMAGE_VIEW_TYPE_3D;
  vci.format = format;
  vci.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  VkImageView v = VK_NULL_HANDLE;
  GL_VK(vkCreateImageView(ctx.device(), &vci, nullptr, &v));
  view_ = UImageView(ctx.device(), v);
}

}  // namespace gridleap::vk
