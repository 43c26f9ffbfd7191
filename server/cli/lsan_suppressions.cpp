// Mesa's lavapipe keeps some allocations (its LLVM JIT, per pipeline) alive past exit, and the
// Vulkan loader unloads the driver before LeakSanitizer reports, so those frames would show as
// "<unknown module>". In sanitizer builds, keep the driver mapped (RTLD_NODELETE) so the report
// names it, and suppress exactly the driver's modules. Linked into the gridleap executable and
// every test executable.
#if defined(__SANITIZE_ADDRESS__)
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
#endif
