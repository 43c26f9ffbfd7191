#pragma once
// The temporary file an import writes before renaming it to the store's name. The import
// command removes it from a signal handler when interrupted, so the name is predictable; an
// import killed outright (SIGKILL, power loss) leaves it, and the next import of the same store
// removes it (remove_stale_import_temps).
#include <string>
#include <unistd.h>

namespace gridleap {

inline std::string import_temp_path(const std::string& out_path) {
  return out_path + "." + std::to_string(::getpid()) + ".partial";
}

// Removes OUT.<pid>.partial beside `out_path` for every pid that is no longer a live process
// (and this process's own); a live import's temporary is left alone. Returns how many it removed.
int remove_stale_import_temps(const std::string& out_path);

}  // namespace gridleap
