#include "store/importer.h"
#include "store/source_reader.h"
#include "store/zarr_source.h"

namespace gridleap {

namespace {
// An OME-Zarr imported: the store keeps its description under another name, since the store's
// levels are its own (section 2), not the image's (level_step reads "ome_zarr").
class ImportedZarr : public VolumeReader {
 public:
  explicit ImportedZarr(std::shared_ptr<BrickSource> src) : reader_(std::move(src)) {
    info_ = reader_.info();
    if (info_.metadata.contains("ome_zarr")) {
      info_.metadata["imported_ome_zarr"] = info_.metadata["ome_zarr"];
      info_.metadata.erase("ome_zarr");
    }
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override { reader_.read_slices(z0, n, out); }

 private:
  SourceReader reader_;
  VolumeInfo info_;
};
}  // namespace

// Kept apart from importer.cpp so that users of the reader overload alone do not pull in
// every input format.
ImportResult import_volume(const std::string& input, const RawOptions& raw, const ImportOptions& opts,
                           const std::string& out_path) {
  if (input.rfind("procedural:", 0) == 0) {
    SourceReader reader(open_source(input));
    return import_volume(reader, opts, out_path);
  }
  if (is_ome_zarr(input)) {
    ImportedZarr reader(open_source(input));
    return import_volume(reader, opts, out_path);
  }
  auto reader = open_volume(input, raw);
  return import_volume(*reader, opts, out_path);
}

}  // namespace gridleap
