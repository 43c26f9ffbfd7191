#pragma once
// A VolumeReader over level 0 of a BrickSource, so that procedural fields (and stores) can be
// imported like any input: `gridleap import procedural:mandelbulb?size=512 -o m.glstore`.
#include <memory>

#include "store/brick_source.h"
#include "store/volume_reader.h"

namespace gridleap {

class SourceReader : public VolumeReader {
 public:
  explicit SourceReader(std::shared_ptr<BrickSource> src) : src_(std::move(src)) {
    static_cast<VolumeInfo&>(info_) = src_->info();
    info_.metadata = src_->info().metadata;
    info_.metadata["imported_from"] = src_->info().spec;
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override {
    src_->read_box(0, {0, 0, z0}, {info_.dims[0], info_.dims[1], z0 + n}, out);
  }

 private:
  std::shared_ptr<BrickSource> src_;
  VolumeInfo info_;
};

}  // namespace gridleap
