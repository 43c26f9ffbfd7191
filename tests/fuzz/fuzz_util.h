#pragma once
// What the harnesses share: a scratch folder of their own (inputs that are files go there), the
// bounded read of a whole volume, and the rule for what may escape a harness: gridleap::Error
// (a one-line error for the user) is the expected answer to bad input; anything else (another
// exception, a sanitizer report, an abort) is a finding.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/volume.h"
#include "store/volume_reader.h"

namespace gridleap::fuzz {

// A folder of this process, emptied between inputs; in memory where there is /dev/shm (a disk
// write per input would be most of a reader harness's time).
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path base = std::filesystem::is_directory("/dev/shm") ? std::filesystem::path("/dev/shm")
                                                                            : std::filesystem::temp_directory_path();
    auto d = base / ("gridleap-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  static const struct Remove {
    ~Remove() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } remove;
  return dir;
}

inline std::string write_scratch(const std::string& name, const uint8_t* data, size_t n) {
  auto p = scratch_dir() / name;
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), std::streamsize(n));
  return p.string();
}

inline void clear_scratch() {
  for (auto& e : std::filesystem::directory_iterator(scratch_dir())) std::filesystem::remove_all(e.path());
}

// Reads every slice the way the importer does (increasing z), up to a budget of voxel bytes so
// that a header claiming a huge volume costs the harness no more than the reader itself spends.
inline void read_volume(VolumeReader& r, size_t budget = size_t(16) << 20) {
  const VolumeInfo& v = r.info();
  GL_CHECK(v.dims[0] > 0 && v.dims[1] > 0 && v.dims[2] > 0);
  if (double(v.dims[0]) * double(v.dims[1]) * double(dtype_size(v.dtype)) > double(budget)) return;
  size_t slice = size_t(v.dims[0]) * size_t(v.dims[1]) * dtype_size(v.dtype);
  std::vector<uint8_t> buf(slice);
  for (int64_t z = 0; z < v.dims[2] && size_t(z + 1) * slice <= budget; ++z) r.read_slices(z, 1, buf.data());
}

// Runs one input through `body`; Error is the expected outcome of bad input.
template <class F>
void expect_errors_only(F&& body) {
  try {
    body();
  } catch (const Error&) {
  }
}

}  // namespace gridleap::fuzz
