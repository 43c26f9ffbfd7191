#pragma once
// A bounded local disk cache of what remote sources fetched (OME-Zarr chunks and shard ranges,
// .glstore disk bricks), so that a restarted server or the next `render` does not fetch them
// again. It lives in a folder of its own (GRIDLEAP_CHUNK_CACHE), never in the data: only remote
// sources use it. Entries are keyed by the source's fingerprint (its URL and metadata: a store's
// index checksums, an image's level shapes, chunking, dtype and codecs) and the object key and
// byte range, and verified on read (the key is stored in the file, the length checked), so a
// damaged entry is a miss. Writes go to a temporary file renamed into place; the folder's total
// size stays under a bound in bytes (least recently used entries are removed first). Several
// processes may share a folder: an entry another process removed is a miss.
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "store/object_store.h"

namespace gridleap {

class DiskChunkCache {
 public:
  // Creates dir if needed and indexes the entries already there (oldest first by mtime).
  // Throws Error when dir cannot be created.
  DiskChunkCache(std::string dir, uint64_t capacity_bytes);
  std::optional<std::vector<uint8_t>> get(const std::string& key);
  // Does nothing for an entry larger than the capacity, or when the folder cannot be written
  // (a cache that fails costs only a fetch).
  void put(const std::string& key, const std::vector<uint8_t>& bytes);

  struct Stats {
    uint64_t hits = 0, misses = 0, evictions = 0, bytes = 0, entries = 0, capacity = 0;
  };
  Stats stats() const;
  const std::string& dir() const { return dir_; }
  // The entry's file for key (whether or not it exists).
  std::string path_of(const std::string& key) const;

  // The process's cache for GRIDLEAP_CHUNK_CACHE (bounded by GRIDLEAP_CHUNK_CACHE_MB, default
  // 1024), or nullptr when it is unset. One object per folder for the process's life, shared by
  // every source.
  static std::shared_ptr<DiskChunkCache> from_env();

 private:
  struct Item {
    uint64_t bytes = 0;
    std::list<std::string>::iterator lru;
  };
  void touch_locked(const std::string& name);
  void evict_locked();
  std::string dir_;
  uint64_t capacity_;
  mutable std::mutex mu_;
  std::list<std::string> lru_;  // file names, most recent at the front
  std::unordered_map<std::string, Item> items_;
  Stats st_;
  uint64_t tmp_seq_ = 0;
};

// inner reading through cache (entries keyed by fingerprint), or inner itself when cache is
// null or inner is not remote.
std::unique_ptr<ObjectStore> with_chunk_cache(std::unique_ptr<ObjectStore> inner, std::shared_ptr<DiskChunkCache> cache,
                                              const std::string& fingerprint);

}  // namespace gridleap
