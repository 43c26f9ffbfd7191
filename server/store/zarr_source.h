#pragma once
// An OME-Zarr multiscale image read in place as a BrickSource: its chunks (inner chunks when
// sharded) are the disk bricks, decoded into the host cache and rebricked into render bricks
// with ghosts across chunks. One channel and one time step are read ("URL?c=1&t=0"). Levels
// are the multiscale's datasets, then levels built in memory from the coarsest as in rendering
// model section 2 until every axis fits one brick. Value ranges of chunks are learnt as they
// are decoded and kept beside the cache, so brick_range answers once a chunk has been seen;
// with GRIDLEAP_RANGE_CACHE=DIR they persist in DIR across runs (never in the image itself).
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/thread_pool.h"
#include "store/brick_source.h"
#include "store/host_cache.h"
#include "store/object_store.h"
#include "store/zarr_metadata.h"

namespace gridleap {

// Edge that levels built from a source's coarsest level must fit (the default store brick).
constexpr int64_t kZarrBuiltLevelBrick = 64;

class ZarrSource : public BrickSource {
 public:
  // spec: a local folder, http(s):// or s3:// URL, optionally followed by "?c=N&t=N".
  // Throws Error on unreadable or invalid metadata, UsageError on a bad channel or time step.
  ZarrSource(const std::string& spec, uint64_t cache_bytes);
  // The same on the image's store, already open, and with what was read of it (key -> bytes,
  // nullopt: missing), which is not read again.
  using Reads = std::map<std::string, std::optional<std::vector<uint8_t>>>;
  ZarrSource(const std::string& spec, uint64_t cache_bytes, std::unique_ptr<ObjectStore> store, Reads read);
  ~ZarrSource() override;
  // Where spec's image is: spec without its "?c=&t=" selection (UsageError on a bad one).
  static std::string location_of(const std::string& spec);
  const SourceInfo& info() const override { return info_; }
  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override;
  std::optional<std::array<double, 2>> brick_range(int level, const Dims3& brick, int b, int g) override;
  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override;
  CacheStats cache_stats() const override;
  // Remote images: the chunks the bricks need and the cache lacks, fetched together (a shard's
  // inner chunks by coalesced ranges, shards and plain chunks in parallel) and decoded.
  void fetch_ahead(const std::vector<std::pair<int, Dims3>>& bricks, int b, int g) override;

  const zarr::Multiscale& multiscale() const { return ms_; }
  int source_levels() const { return int(ms_.levels.size()); }
  // The file learnt ranges persist in (empty without GRIDLEAP_RANGE_CACHE).
  const std::string& range_file() const { return range_file_; }
  // Chunk (disk brick) edge per axis x, y, z of a level read from the source.
  const Dims3& chunk_dims(int level) const { return lv_[level].chunk; }

 private:
  struct Level {
    Dims3 chunk{}, grid{};           // chunk edge and chunk count per axis (source levels)
    std::vector<uint8_t> built;      // voxels of a level built in memory, x fastest
    size_t key_base = 0;             // first host cache key of the level's chunks
  };
  struct Range {
    float lo = 0, hi = 0;
    bool known = false;
  };
  HostCache::Value chunk(int level, const Dims3& pos);
  // The array index of a chunk (its channel and time step chosen).
  std::vector<int64_t> chunk_index(int level, const Dims3& pos) const;
  size_t cache_key(int level, const Dims3& pos) const;
  std::vector<uint8_t> decode(int level, const Dims3& pos);
  // A chunk from its stored bytes (none: all fill value), its range learnt.
  std::vector<uint8_t> decode_stored(int level, const Dims3& pos, std::optional<std::vector<uint8_t>> stored);
  std::optional<std::vector<uint8_t>> fetch(const zarr::Array& a, const std::vector<int64_t>& idx);
  std::shared_ptr<const std::vector<uint64_t>> shard_index(const zarr::Array& a, const std::string& key);
  // The shard holding chunk idx of a sharded array, and the chunk's place in its index.
  std::vector<int64_t> shard_of(const zarr::Array& a, const std::vector<int64_t>& idx, size_t* inner) const;
  // Chunks of one level fetched together and decoded, in the order given (fetch_ahead).
  // The image's metadata, reading through `read` first (zarr_open.cpp).
  static zarr::Multiscale read_metadata(ObjectStore& store, Reads read);
  std::vector<HostCache::Value> fetch_many(const std::vector<std::pair<int, Dims3>>& chunks);
  void check_level(int level) const;
  // Voxels lo + [0, len) of a level, each coordinate clamped to the level.
  void gather(int level, const Dims3& lo, const Dims3& len, void* out);
  void build_levels();
  // The image's URL and its levels' metadata: what keys learnt ranges and cached chunks.
  std::string metadata_id() const;
  void load_ranges();
  void save_ranges();

  std::string spec_;
  bool remote_ = false;
  std::unique_ptr<ObjectStore> store_;
  zarr::Multiscale ms_;
  int64_t c_ = 0, t_ = 0;
  std::vector<Level> lv_;
  HostCache cache_;
  SourceInfo info_;
  std::mutex mu_;  // ranges_ and shards_
  std::vector<std::vector<Range>> ranges_;
  std::string range_file_;  // where learnt ranges persist; empty: they do not
  bool ranges_dirty_ = false;
  std::unordered_map<std::string, std::shared_ptr<const std::vector<uint64_t>>> shards_;
  std::atomic<uint64_t> io_ns_{0}, dec_ns_{0};
  std::unique_ptr<ThreadPool> fetchers_;  // remote images: fetch_ahead's requests in parallel
};

// True when spec (without its "?c=&t=" selection) names an OME-Zarr image. For a URL, Error when
// the server cannot tell (403, wrong credentials, down after retries), naming the URL.
bool is_ome_zarr(const std::string& spec);
// The image spec names, or null when it names none (is_ome_zarr's test, errors included): the
// object store and the root metadata that test read are the image's, not read a second time
// (on a remote store, a second connection and round trip).
std::shared_ptr<ZarrSource> open_ome_zarr(const std::string& spec, uint64_t cache_bytes);

}  // namespace gridleap
