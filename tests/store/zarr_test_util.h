#pragma once
// Shared by the OME-Zarr tests: the test venv's Python (deploy/install-python.sh), whose
// zarr-python and ome-zarr-py write and read the images.
#include <cstdlib>
#include <string>

namespace gltest {

inline std::string test_python() {
  if (const char* e = std::getenv("GRIDLEAP_PYENV")) return std::string(e) + "/bin/python";
  return std::string(GRIDLEAP_SOURCE_DIR) + "/build/venv-python/bin/python";
}

}  // namespace gltest
