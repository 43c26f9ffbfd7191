// ZarrSource's reading ahead (BrickSource::fetch_ahead): the chunks a request list needs, fetched
// together, a shard's inner chunks as coalesced ranges and objects in parallel, and decoded into
// the host cache before the loaders ask for them.
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <map>
#include <set>
#include <unordered_map>

#include "store/zarr_source.h"

namespace gridleap {

std::vector<HostCache::Value> ZarrSource::fetch_many(const std::vector<std::pair<int, Dims3>>& chunks) {
  // Work items, of every level at once: a shard's chunks (one coalesced read of their ranges),
  // or one plain chunk. Shard keys carry their level's path.
  struct Shard {
    int level;
    std::vector<std::pair<size_t, size_t>> list;  // (chunk, inner chunk)
  };
  std::map<std::string, Shard> by_shard;
  std::vector<size_t> plain;  // chunks of unsharded levels
  for (size_t i = 0; i < chunks.size(); ++i) {
    const auto& [level, p] = chunks[i];
    const auto& a = ms_.levels[level];
    if (!a.sharding) {
      plain.push_back(i);
      continue;
    }
    size_t inner = 0;
    auto& sh = by_shard[a.chunk_key(shard_of(a, chunk_index(level, p), &inner))];
    sh.level = level;
    sh.list.push_back({i, inner});
  }
  std::vector<std::string> shard_keys;
  for (auto& [key, shard] : by_shard) shard_keys.push_back(key);
  const size_t n_plain = plain.size(), n_items = n_plain + shard_keys.size();
  std::vector<HostCache::Value> out(chunks.size());
  // The fetchers decode at the caller's priority (a server's loaders run niced below its render
  // thread): a thread is only ever niced further, which needs no privilege (Linux, per thread).
  errno = 0;
  const int caller_nice = getpriority(PRIO_PROCESS, id_t(syscall(SYS_gettid)));
  const bool know_nice = errno == 0;
  fetchers_->parallel_for(n_items, [&](size_t w) {
    if (know_nice) {
      id_t tid = id_t(syscall(SYS_gettid));
      errno = 0;
      int now = getpriority(PRIO_PROCESS, tid);
      if (errno == 0 && now < caller_nice) setpriority(PRIO_PROCESS, tid, caller_nice);
    }
    std::vector<std::optional<std::vector<uint8_t>>> stored;
    std::vector<size_t> which;
    auto t0 = std::chrono::steady_clock::now();
    if (w < n_plain) {
      which = {plain[w]};
      const auto& [level, p] = chunks[which[0]];
      stored.push_back(store_->get(ms_.levels[level].chunk_key(chunk_index(level, p))));
    } else {
      const std::string& key = shard_keys[w - n_plain];
      const Shard& shard = by_shard.at(key);
      const auto& list = shard.list;
      auto index = shard_index(ms_.levels[shard.level], key);
      std::vector<ObjectStore::Range> ranges;
      std::vector<size_t> at;  // of list, those with bytes
      for (size_t k = 0; k < list.size(); ++k) {
        which.push_back(list[k].first);
        stored.emplace_back();
        uint64_t off = index ? (*index)[2 * list[k].second] : ~uint64_t(0);
        uint64_t len = index ? (*index)[2 * list[k].second + 1] : ~uint64_t(0);
        if (off == ~uint64_t(0) && len == ~uint64_t(0)) continue;  // all fill value
        ranges.push_back({off, len});
        at.push_back(k);
      }
      auto got = ranges.empty() ? std::vector<std::vector<uint8_t>>{} : store_->get_ranges(key, ranges);
      for (size_t r = 0; r < at.size(); ++r) stored[at[r]] = std::move(got[r]);
    }
    io_ns_ += uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count());
    for (size_t k = 0; k < which.size(); ++k) {
      const auto& [level, p] = chunks[which[k]];
      out[which[k]] = std::make_shared<const std::vector<uint8_t>>(decode_stored(level, p, std::move(stored[k])));
    }
  });
  return out;
}

void ZarrSource::fetch_ahead(const std::vector<std::pair<int, Dims3>>& bricks, int b, int g) {
  if (!fetchers_ || b < 1 || g < 0) return;
  // Most wanted first, each once, and at most a quarter of the cache: more would evict what
  // the same list needs (and hold it all in memory until it is decoded).
  std::map<int, std::vector<Dims3>> want;  // level -> chunks
  std::set<std::pair<int, std::array<int64_t, 3>>> seen;
  const uint64_t budget = cache_.stats().capacity / 4;
  uint64_t bytes = 0;
  for (const auto& [level, brick] : bricks) {
    if (bytes >= budget) break;
    if (level < 0 || level >= source_levels()) continue;  // built levels are in memory
    const Dims3& n = info_.levels[level].dims;
    const Level& lv = lv_[level];
    Dims3 gr = brick_grid(n, b);
    int64_t lo[3], hi[3];
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      inside = inside && brick[a] >= 0 && brick[a] < gr[a];
      lo[a] = std::clamp(brick[a] * b - g, int64_t(0), n[a] - 1) / lv.chunk[a];
      hi[a] = std::clamp(brick[a] * b + b + g - 1, int64_t(0), n[a] - 1) / lv.chunk[a];
    }
    if (!inside) continue;  // the read reports it
    const uint64_t chunk_bytes = uint64_t(lv.chunk[0] * lv.chunk[1] * lv.chunk[2]) * dtype_size(info_.dtype);
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
      for (int64_t y = lo[1]; y <= hi[1]; ++y)
        for (int64_t x = lo[0]; x <= hi[0]; ++x)
          if (seen.insert({level, {x, y, z}}).second && !cache_.contains(cache_key(level, {x, y, z}))) {
            want[level].push_back({x, y, z});
            bytes += chunk_bytes;
          }
  }
  // One round for every level's chunks: the shards of several levels are fetched together.
  std::unordered_map<uint64_t, std::pair<int, Dims3>> at;
  std::vector<uint64_t> keys;
  for (const auto& [level, list] : want)
    for (const Dims3& d : list) {
      keys.push_back(cache_key(level, d));
      at[keys.back()] = {level, d};
    }
  if (keys.empty()) return;
  cache_.load_many(keys, [&](const std::vector<uint64_t>& claimed) {
    std::vector<std::pair<int, Dims3>> chunks;
    for (uint64_t k : claimed) chunks.push_back(at.at(k));
    return fetch_many(chunks);
  });
}

}  // namespace gridleap
