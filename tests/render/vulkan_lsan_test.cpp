// Mesa's lavapipe keeps some allocations (its LLVM JIT, per pipeline) alive past exit, and the
// Vulkan loader unloads the driver before LeakSanitizer reports, so those frames would show as
// "<unknown module>". Keeping the driver mapped (RTLD_NODELETE) lets the report name it, and
// the suppressions below cover exactly the driver's modules for this test executable.
#include <dlfcn.h>

extern "C" const char* __lsan_default_suppressions() {
  return "leak:libLLVM\n"
         "leak:libvulkan_lvp\n";
}

namespace {
struct KeepDriverMapped {
  KeepDriverMapped() { dlopen("libvulkan_lvp.so", RTLD_NOW | RTLD_NODELETE); }
} keep_driver_mapped;
}  // namespace
