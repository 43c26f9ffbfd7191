#pragma once
// Where the renderer's bricks come from: a store on disk (rebricked through the host cache)
// or a procedural field. Every method is thread-safe.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/volume.h"

namespace gridleap {

struct SourceInfo : VolumeInfo {
  std::string id;                 // catalog name: store file name without extension, or "mandelbulb"
  std::string spec;               // what open_source was given
  std::vector<LevelDesc> levels;  // level 0 first (rendering model section 2)
  int64_t disk_brick = 0;         // B of the store; 0 for procedural sources
  int64_t ghost = 0;              // G of the store
  std::string compression;        // "lz4", "zstd", "none"; "procedural"
  uint64_t file_bytes = 0;        // size on disk; 0 for procedural
};

struct CacheStats {
  uint64_t hits = 0, misses = 0, evictions = 0;
  uint64_t bytes = 0, capacity = 0, entries = 0;
  double io_ms = 0, decompress_ms = 0;  // spent on cache misses, cumulative
  // Remote sources' transport (HTTP, S3), cumulative: requests sent (retries included), body
  // bytes received, retries, and the summed request latency. Zero for local files.
  uint64_t fetch_requests = 0, fetch_bytes = 0, fetch_retries = 0;
  double fetch_ms = 0;
};

class BrickSource {
 public:
  virtual ~BrickSource() = default;
  virtual const SourceInfo& info() const = 0;

  // Render brick `brick` (grid coordinates in bricks of edge b) of `level`, with g ghost voxels
  // on each side: (b+2g)^3 voxels written to out, native dtype, x fastest. Voxel (i, j, k) of
  // out is level voxel (brick*b - g + (i, j, k)) clamped to the level (clamp to edge), so every
  // brick is full size. b is 16, 32, 64 (or the disk brick size); g is 0..4.
  virtual void read_brick(int level, const Dims3& brick, int b, int g, void* out) = 0;

  // A conservative value range of that render brick (ghosts included) if known without reading
  // voxels (a store's index); nullopt where only reading tells (procedural sources).
  virtual std::optional<std::array<double, 2>> brick_range(int level, const Dims3& brick, int b,
                                                           int g) = 0;

  // Voxels of the half-open box [lo, hi) of a level, native dtype, x fastest, no ghosts.
  virtual void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) = 0;

  // Render bricks (level, brick) that are about to be read, most wanted first: a remote source
  // fetches what they need together (neighbours coalesced, the rest in parallel) instead of one
  // round trip per read. A hint: errors are left for the reads, which report them.
  virtual void fetch_ahead(const std::vector<std::pair<int, Dims3>>& bricks, int b, int g) {
    (void)bricks, (void)b, (void)g;
  }

  virtual CacheStats cache_stats() const { return {}; }
};

// "procedural:mandelbulb?size=N", "procedural:marschner-lobb?size=N" or a store path.
// cache_bytes bounds the host cache of decoded disk bricks. Throws Error on a missing or
// corrupt store, UsageError on a malformed spec.
std::shared_ptr<BrickSource> open_source(const std::string& spec, uint64_t cache_bytes = 1ull << 30);

}  // namespace gridleap
