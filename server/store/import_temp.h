#pragma once
// The temporary file an import writes before renaming it to the store's name. The import
// command removes it from a signal handler when interrupted, so the name is predictable.
#include <string>
#include <unistd.h>

namespace gridleap {

inline std::string import_temp_path(const std::string& out_path) {
  return out_path + "." + std::to_string(::getpid()) + ".partial";
}

}  // namespace gridleap
