#pragma once
// The headless Vulkan compute context: instance (with the validation layer and a messenger that
// collects what it says, when asked), the chosen physical device, one compute queue.
#include <vulkan/vulkan.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "render/vk_objects.h"

namespace gridleap::vk {

struct DeviceChoice {
  int index = -1;
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
};

// Ranks devices discrete > integrated > virtual > CPU; `requested` >= 0 (or GRIDLEAP_DEVICE when
// requested is -1) picks by index instead. Throws Error when none fits.
int choose_device(const std::vector<VkPhysicalDeviceProperties>& props, int requested);

class PipelineLibrary;

// One per process and physical device (Context::shared): every renderer, session and batch
// frame on the device shares its queue, its pipelines and their on-disk cache.
class Context {
 public:
  Context(bool validation, int device_index);
  // The process's context for (validation, device_index), made on first use and kept while
  // anyone holds it.
  static std::shared_ptr<Context> shared(bool validation, int device_index);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical() const { return phys_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return family_; }
  const VkPhysicalDeviceProperties& props() const { return props_; }
  const DeviceChoice& choice() const { return choice_; }
  bool validation() const { return validation_; }

  // A memory type with all of `required` (and `preferred` too, if one has it).
  uint32_t memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                       VkMemoryPropertyFlags preferred) const;
  const VkPhysicalDeviceMemoryProperties& memory_props() const { return mem_props_; }

  // Messages the validation layer reported since the last call.
  std::vector<std::string> take_messages();
  void add_message(std::string m);

  PipelineLibrary& pipelines() { return *pipelines_; }

  // Records with fn into a one-time command buffer, submits and waits. Thread-safe: renderers
  // on several threads share the queue.
  template <typename F>
  void run_once(F&& fn) {
    std::lock_guard<std::mutex> lk(submit_mu_);
    VkCommandBuffer cb = begin_commands();
    fn(cb);
    submit_and_wait(cb);
  }
  VkCommandBuffer begin_commands();
  void submit_and_wait(VkCommandBuffer cb);

  // Records with fn into the upload command buffer and submits it without waiting for it:
  // the host goes on (page-table edits, tile ranges, the raycast's recording) while the device
  // copies. Later submissions on the queue see its writes when fn ends with a barrier into their
  // stage (submission order spans submissions). One upload is in flight at a time: this and
  // wait_upload() wait for the one before, whose staging memory is free only then.
  // Uploads are numbered from 1 in submission order; returns this one's number.
  template <typename F>
  uint64_t submit_upload(F&& fn) {
    std::lock_guard<std::mutex> lk(submit_mu_);
    wait_upload_locked();
    begin(upload_cmd_);
    fn(upload_cmd_);
    submit(upload_cmd_, upload_fence_);
    upload_pending_ = true;
    return ++uploads_submitted_;
  }
  void wait_upload() {
    std::lock_guard<std::mutex> lk(submit_mu_);
    wait_upload_locked();
  }
  // The number of the last upload known to have completed, asking the device without waiting.
  uint64_t uploads_completed();

 private:
  void release();
  // Resets cb and begins it for one submission.
  void begin(VkCommandBuffer cb);
  // Ends cb and submits it to the queue, to signal fence.
  void submit(VkCommandBuffer cb, VkFence fence);
  // Waits for fence, bounded: a hung device surfaces as an error naming `what`, not a hang.
  void wait(VkFence fence, const char* what);
  void wait_upload_locked();
  bool validation_ = false;
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice phys_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties props_{};
  VkPhysicalDeviceMemoryProperties mem_props_{};
  DeviceChoice choice_;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t family_ = 0;
  VkCommandPool cmd_pool_ = VK_NULL_HANDLE;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkCommandBuffer upload_cmd_ = VK_NULL_HANDLE;
  VkFence upload_fence_ = VK_NULL_HANDLE;
  bool upload_pending_ = false;  // under submit_mu_
  uint64_t uploads_submitted_ = 0;  // under submit_mu_
  std::mutex msg_mu_;
  std::vector<std::string> messages_;
  std::mutex submit_mu_;
  std::unique_ptr<PipelineLibrary> pipelines_;
};

// Barrier making shader/transfer writes visible to the next compute or host access.
void memory_barrier(VkCommandBuffer cb, VkPipelineStageFlags src, VkAccessFlags src_access,
                    VkPipelineStageFlags dst, VkAccessFlags dst_access);

}  // namespace gridleap::vk
