#pragma once
// Move-only RAII owners of Vulkan objects. A failing vk* call that can fail at run time
// (out of memory, device lost) throws gridleap::Error naming the call.
#include <vulkan/vulkan.h>

#include <string>
#include <utility>

#include "core/error.h"

namespace gridleap::vk {

const char* result_name(VkResult r);
[[noreturn]] void throw_vk(const char* what, VkResult r);

#define GL_VK(call)                                          \
  do {                                                       \
    VkResult gl_vk_r_ = (call);                              \
    if (gl_vk_r_ < 0) ::gridleap::vk::throw_vk(#call, gl_vk_r_); \
  } while (0)

// An object owned through its VkDevice and destroyed by Destroy.
template <typename T, void (*Destroy)(VkDevice, T, const VkAllocationCallbacks*)>
class DeviceHandle {
 public:
  DeviceHandle() = default;
  DeviceHandle(VkDevice dev, T h) : dev_(dev), h_(h) {}
  DeviceHandle(const DeviceHandle&) = delete;
  DeviceHandle& operator=(const DeviceHandle&) = delete;
  DeviceHandle(DeviceHandle&& o) noexcept : dev_(o.dev_), h_(std::exchange(o.h_, T(VK_NULL_HANDLE))) {}
  DeviceHandle& operator=(DeviceHandle&& o) noexcept {
    if (this != &o) {
      reset();
      dev_ = o.dev_;
      h_ = std::exchange(o.h_, T(VK_NULL_HANDLE));
    }
    return *this;
  }
  ~DeviceHandle() { reset(); }
  void reset() {
    if (h_ != T(VK_NULL_HANDLE)) Destroy(dev_, h_, nullptr);
    h_ = T(VK_NULL_HANDLE);
  }
  T get() const { return h_; }
  explicit operator bool() const { return h_ != T(VK_NULL_HANDLE); }

 private:
  VkDevice dev_ = VK_NULL_HANDLE;
  T h_ = T(VK_NULL_HANDLE);
};

using UBuffer = DeviceHandle<VkBuffer, vkDestroyBuffer>;
using UImage = DeviceHandle<VkImage, vkDestroyImage>;
using UImageView = DeviceHandle<VkImageView, vkDestroyImageView>;
using USampler = DeviceHandle<VkSampler, vkDestroySampler>;
using UBufferView = DeviceHandle<VkBufferView, vkDestroyBufferView>;
using UMemory = DeviceHandle<VkDeviceMemory, vkFreeMemory>;
using UShaderModule = DeviceHandle<VkShaderModule, vkDestroyShaderModule>;
using UPipeline = DeviceHandle<VkPipeline, vkDestroyPipeline>;
using UPipelineLayout = DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>;
using UDescriptorSetLayout = DeviceHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using UDescriptorPool = DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool>;
using UCommandPool = DeviceHandle<VkCommandPool, vkDestroyCommandPool>;
using UFence = DeviceHandle<VkFence, vkDestroyFence>;
using UQueryPool = DeviceHandle<VkQueryPool, vkDestroyQueryPool>;

class Context;

// A buffer with its own memory; host-visible ones stay mapped for their lifetime.
class Buffer {
 public:
  Buffer() = default;
  Buffer(const Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible);
  VkBuffer get() const { return buf_.get(); }
  VkDeviceSize size() const { return size_; }
  void* mapped() const { return mapped_; }
  template <typename T>
  T* as() const { return static_cast<T*>(mapped_); }
  explicit operator bool() const { return bool(buf_); }

 private:
  UMemory mem_;  // destroyed after buf_ (members go in reverse order)
  UBuffer buf_;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
};

// A 3D single-channel image in device memory, sampled by compute shaders.
class Image3D {
 public:
  Image3D() = default;
  Image3D(const Context& ctx, VkFormat format, uint32_t w, uint32_t h, uint32_t d);
  VkImage get() const { return img_.get(); }
  VkImageView view() const { return view_.get(); }
  explicit operator bool() const { return bool(img_); }

 private:
  UMemory mem_;
  UImage img_;
  UImageView view_;
};

}  // namespace gridleap::vk
