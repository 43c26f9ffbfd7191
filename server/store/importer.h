#pragma once
// Building a store from an input volume (gridleap import).
#include <cstdint>
#include <string>

#include "store/volume_reader.h"

namespace gridleap {

struct ImportOptions {
  int64_t brick = 64;              // disk brick edge B: power of two, 16..256
  int64_t ghost = 1;               // G ghost voxels on each side
  std::string compression = "lz4"; // lz4 | zstd | none
  int threads = 0;                 // encode threads; 0: all cores
  bool progress = true;            // a bar on a terminal
};

struct ImportResult {
  uint64_t input_bytes = 0, output_bytes = 0, bricks = 0;
  double seconds = 0;
};

// Streams `input` (any format open_volume takes) into a store at out_path. Writes under a
// temporary name beside out_path and renames at the end: a failure leaves no store behind.
ImportResult import_volume(const std::string& input, const RawOptions& raw,
                           const ImportOptions& opts, const std::string& out_path);
// Same from an opened reader (benches and tests feed synthetic readers).
ImportResult import_volume(VolumeReader& reader, const ImportOptions& opts,
                           const std::string& out_path);

}  // namespace gridleap
