#pragma once
// Streaming readers of input volumes (raw, NRRD, NIfTI-1, TIFF stacks).
#include <memory>
#include <optional>
#include <string>

#include "core/volume.h"

namespace gridleap {

// Options for headerless raw input (from the import command line).
struct RawOptions {
  std::optional<Dims3> dims;
  std::optional<DType> dtype;
  std::array<double, 3> spacing{1, 1, 1};
  bool big_endian = false;
};

class VolumeReader {
 public:
  virtual ~VolumeReader() = default;
  // dims, dtype, spacing and metadata; value_range is not known until the data are read.
  virtual const VolumeInfo& info() const = 0;
  // Reads z-slices [z0, z0 + n) into out: nx*ny*n voxels, native dtype and host byte order,
  // x fastest. Calls come with increasing z0, so readers may stream. Throws Error naming the
  // file on short or corrupt data.
  virtual void read_slices(int64_t z0, int64_t n, void* out) = 0;
};

// Chooses the reader from the path: a folder (TIFF stack), .tif/.tiff, .nrrd/.nhdr,
// .nii/.nii.gz, anything else is raw and needs raw.dims and raw.dtype.
std::unique_ptr<VolumeReader> open_volume(const std::string& path, const RawOptions& raw);

}  // namespace gridleap
