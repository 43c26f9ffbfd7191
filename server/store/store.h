#pragma once
// Reading a .glstore: the index, disk bricks (checksummed, decoded), and the store-backed
// BrickSource that rebricks disk bricks of edge B into render bricks of edge b <= B.
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "store/brick_source.h"
#include "store/host_cache.h"
#include "store/object_store.h"
#include "store/store_format.h"

namespace gridleap {

class Store {
 public:
  // path is a file or a URL (open_object_store). Throws Error naming it on a missing,
  // truncated or corrupt store or a failed transfer.
  explicit Store(const std::string& path);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::string& path() const { return path_; }
  const store::Header& header() const { return header_; }
  uint64_t file_bytes() const { return file_bytes_; }
  const std::vector<store::IndexEntry>& entries() const { return entries_; }
  size_t entry_index(int level, const Dims3& pos) const;
  const store::IndexEntry& entry(int level, const Dims3& pos) const {
    return entries_[entry_index(level, pos)];
  }
  Dims3 grid(int level) const { return brick_grid(header_.levels[level].dims, header_.brick); }
  // Voxels per axis of a stored disk brick: its extent plus the ghosts on both sides.
  Dims3 stored_dims(int level, const Dims3& pos) const;
  // Sum over all disk bricks of their stored voxels, and over all levels of their voxels.
  uint64_t stored_voxels() const;
  uint64_t level_voxels() const;
  // The decoded voxels of a disk brick; Error on a checksum mismatch or undecodable bytes.
  std::vector<uint8_t> read_brick(size_t index) const;
  // Several at once: one batched read (bricks stored back to back in one request, the others in
  // parallel, on remote stores).
  std::vector<std::vector<uint8_t>> read_bricks(const std::vector<size_t>& indices) const;
  // indices plus the bricks stored between any two of them less than `gap` bytes apart: a
  // coalesced read fetches those bytes anyway, so they may as well be decoded and kept.
  std::vector<size_t> fill_gaps(std::vector<size_t> indices, uint64_t gap) const;
  bool remote() const;
  TransportStats transport_stats() const;
  double io_ms() const { return io_ns_.load() / 1e6; }
  double decompress_ms() const { return dec_ns_.load() / 1e6; }

 private:
  std::vector<uint8_t> decode_brick(size_t index, const std::vector<uint8_t>& compressed) const;
  std::string path_;
  std::unique_ptr<ObjectStore> obj_;
  uint64_t file_bytes_ = 0;
  store::Header header_;
  std::vector<store::IndexEntry> entries_;
  std::vector<size_t> level_first_;  // index of each level's first entry
  std::vector<size_t> by_offset_;    // entry indices in file order
  mutable std::atomic<uint64_t> io_ns_{0}, dec_ns_{0};
};

class StoreSource : public BrickSource {
 public:
  StoreSource(const std::string& path, uint64_t cache_bytes);
  const SourceInfo& info() const override { return info_; }
  void read_brick(int level, const Dims3& brick, int b, int g, void* out) override;
  std::optional<std::array<double, 2>> brick_range(int level, const Dims3& brick, int b,
                                                   int g) override;
  void read_box(int level, const Dims3& lo, const Dims3& hi, void* out) override;
  CacheStats cache_stats() const override;
  void fetch_ahead(const std::vector<std::pair<int, Dims3>>& bricks, int b, int g) override;
  const Store& store() const { return store_; }

 private:
  HostCache::Value disk_brick(int level, const Dims3& pos);
  void prefetch(int level, const std::vector<Dims3>& bricks);
  void check_render_brick(int level, const Dims3& brick, int b, int g) const;
  Store store_;
  HostCache cache_;
  SourceInfo info_;
};

}  // namespace gridleap
