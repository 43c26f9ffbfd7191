#pragma once
// Writing a BrickSource as an OME-Zarr multiscale image: every level, axes z, y, x, the
// multiscales metadata (NGFF 0.4 on Zarr v2 or 0.5 on Zarr v3, optionally sharded) and the
// value range as the channel's omero window. Written into a temporary folder beside the
// output and renamed, so a failed export leaves nothing.
#include <cstdint>
#include <string>

#include "store/brick_source.h"

namespace gridleap {

struct ZarrWriteOptions {
  int zarr_version = 3;
  int64_t chunk = 64;        // chunk edge (inner chunk when sharded)
  int64_t shard = 0;         // shard edge (Zarr v3 only; a multiple of chunk); 0: no sharding
  std::string codec = "blosc";  // "blosc" (lz4, byte shuffle), "zstd", "none"
};

struct ZarrWriteResult {
  uint64_t chunks = 0, empty_chunks = 0, bytes = 0, objects = 0;
  double seconds = 0;
};

// Throws UsageError for bad options or an existing output, Error on a write failure.
ZarrWriteResult write_ome_zarr(BrickSource& src, const std::string& out, const ZarrWriteOptions& opts);

}  // namespace gridleap
