#pragma once
// Decoded disk bricks in host memory: LRU, bounded in bytes, thread-safe. Concurrent misses on
// one key run the loader once; the others wait for its result.
#include <cstdint>
#include <functional>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "store/brick_source.h"

namespace gridleap {

class HostCache {
 public:
  using Value = std::shared_ptr<const std::vector<uint8_t>>;
  explicit HostCache(uint64_t capacity_bytes);
  HostCache(const HostCache&) = delete;
  HostCache& operator=(const HostCache&) = delete;

  // The cached value of `key`, or load()'s result, which is then cached (an entry larger than
  // the whole capacity is returned but not kept). Rethrows load()'s exception to every waiter.
  Value get(uint64_t key, const std::function<Value()>& load);
  // Loads, with one call, those of `keys` that are neither cached nor being loaded, and caches
  // them; concurrent get()s of those keys wait for this load instead of starting their own. For
  // sources that fetch several entries cheaper together than one by one (remote stores).
  void load_many(const std::vector<uint64_t>& keys,
                 const std::function<std::vector<Value>(const std::vector<uint64_t>&)>& load);
  bool contains(uint64_t key) const;
  CacheStats stats() const;  // hits, misses, evictions, bytes, capacity, entries
  void clear();

 private:
  struct Entry {
    uint64_t key;
    Value value;
  };
  void evict_locked();
  void insert_locked(uint64_t key, const Value& v);
  uint64_t capacity_;
  mutable std::mutex mu_;
  std::list<Entry> lru_;  // front: most recently used
  std::unordered_map<uint64_t, std::list<Entry>::iterator> map_;
  std::unordered_map<uint64_t, std::shared_future<Value>> loading_;
  uint64_t bytes_ = 0, hits_ = 0, misses_ = 0, evictions_ = 0;
};

}  // namespace gridleap
