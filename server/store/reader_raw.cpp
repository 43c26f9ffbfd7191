// Headerless raw volumes: dims and dtype come from the command line and must account for every
// byte of the file.
#include "core/error.h"
#include "store/readers_internal.h"

namespace gridleap::readers {

std::unique_ptr<VolumeReader> open_raw(const std::string& path, const RawOptions& raw) {
  if (!raw.dims || !raw.dtype)
    throw UsageError(path + ": raw input needs --dims X,Y,Z and --dtype "
                     "(or a .nrrd, .nhdr, .nii, .nii.gz, .tif or .tiff name)");
  const Dims3& d = *raw.dims;
  if (d[0] < 1 || d[1] < 1 || d[2] < 1)
    throw UsageError(path + ": --dims must be positive, got " + std::to_string(d[0]) + "," +
                     std::to_string(d[1]) + "," + std::to_string(d[2]));
  for (double s : raw.spacing)
    if (!(s > 0)) throw UsageError(path + ": --spacing must be positive");
  StreamLayout lay;
  lay.path = path;
  lay.info.dims = d;
  lay.info.dtype = *raw.dtype;
  lay.info.spacing = raw.spacing;
  lay.info.metadata["format"] = "raw";
  lay.stored_size = dtype_size(*raw.dtype);
  lay.swap = lay.stored_size > 1 && raw.big_endian != host_is_big_endian();
  const uint64_t expected = uint64_t(d[0]) * uint64_t(d[1]) * uint64_t(d[2]) * lay.stored_size;
  const uint64_t actual = file_size_of(path);
  if (actual != expected)
    throw Error(path + ": size " + std::to_string(actual) + " bytes does not match --dims " +
                std::to_string(d[0]) + "," + std::to_string(d[1]) + "," + std::to_string(d[2]) +
                " x " + dtype_name(*raw.dtype) + " = " + std::to_string(expected) + " bytes");
  return std::make_unique<StreamReader>(std::move(lay), [path] { return open_file_source(path, 0); });
}

}  // namespace gridleap::readers
