#pragma once
// The transport figures as `render --stats`, `bench render`, a stream's stats and /metrics show
// them: a remote source's requests, bytes, retries and latency, and the process's local chunk
// cache (GRIDLEAP_CHUNK_CACHE), which serves reads that then need no request.
#include <nlohmann/json.hpp>

#include "store/brick_source.h"
#include "store/chunk_cache.h"

namespace gridleap {

inline nlohmann::json transport_json(const CacheStats& c) {
  return {{"requests", c.fetch_requests}, {"bytes", c.fetch_bytes}, {"retries", c.fetch_retries},
          {"latency_ms", c.fetch_ms}};
}

// The process's chunk cache, or null when there is none.
inline nlohmann::json disk_cache_json() {
  auto cache = DiskChunkCache::from_env();
  if (!cache) return nullptr;
  auto s = cache->stats();
  return {{"hits", s.hits}, {"misses", s.misses}, {"evictions", s.evictions}, {"bytes", s.bytes},
          {"entries", s.entries}, {"capacity", s.capacity}};
}

}  // namespace gridleap
