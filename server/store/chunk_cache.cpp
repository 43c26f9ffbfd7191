#include "store/chunk_cache.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "core/error.h"

namespace fs = std::filesystem;

namespace gridleap {

namespace {

constexpr char kMagic[8] = {'G', 'L', 'C', 'H', 'U', 'N', 'K', '1'};
constexpr const char* kExt = ".chunk";

uint64_t fnv1a(const std::string& s, uint64_t h) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// 128 bits of name: collisions are also caught by the key stored in the file.
std::string name_of(const std::string& key) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(fnv1a(key, 1469598103934665603ull)),
                static_cast<unsigned long long>(fnv1a(key, 0x9e3779b97f4a7c15ull)));
  return std::string(buf) + kExt;
}

std::string sub_path(const std::string& dir, const std::string& name) {
  return (fs::path(dir) / name.substr(0, 2) / name).string();
}

}  // namespace

DiskChunkCache::DiskChunkCache(std::string dir, uint64_t capacity_bytes) : dir_(std::move(dir)), capacity_(capacity_bytes) {
  std::error_code ec;
  fs::create_directories(fs::path(dir_) / "tmp", ec);
  if (ec) throw Error(dir_ + ": cannot create the chunk cache folder: " + ec.message());
  std::vector<std::pair<fs::file_time_type, std::pair<std::string, uint64_t>>> found;
  for (auto it = fs::recursive_directory_iterator(dir_, ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.parent_path().filename() == "tmp") {
      // A write that died before its rename: an orphan of a crashed process, or of one still
      // writing (then its rename fails and that entry is only not cached).
      std::error_code rm;
      if (it->is_regular_file(rm)) fs::remove(p, rm);
      continue;
    }
    if (!it->is_regular_file(ec) || p.extension() != kExt) continue;
    std::error_code e2;
    found.push_back({fs::last_write_time(p, e2), {p.filename().string(), uint64_t(fs::file_size(p, e2))}});
  }
  std::sort(found.begin(), found.end());
  std::lock_guard lk(mu_);
  for (auto& [t, f] : found) {
    lru_.push_front(f.first);
    items_[f.first] = {f.second, lru_.begin()};
    st_.bytes += f.second;
  }
  evict_locked();
}

std::string DiskChunkCache::path_of(const std::string& key) const { return sub_path(dir_, name_of(key)); }

void DiskChunkCache::touch_locked(const std::string& name) {
  auto it = items_.find(name);
  if (it == items_.end()) return;
  lru_.splice(lru_.begin(), lru_, it->second.lru);
}

void DiskChunkCache::evict_locked() {
  while (st_.bytes > capacity_ && !lru_.empty()) {
    std::string name = lru_.back();
    lru_.pop_back();
    st_.bytes -= items_[name].bytes;
    items_.erase(name);
    std::error_code ec;
    fs::remove(sub_path(dir_, name), ec);
    st_.evictions++;
  }
  st_.entries = items_.size();
}

std::optional<std::vector<uint8_t>> DiskChunkCache::get(const std::string& key) {
  const std::string name = name_of(key), path = sub_path(dir_, name);
  std::ifstream f(path, std::ios::binary);
  auto miss = [&]() -> std::optional<std::vector<uint8_t>> {
    std::lock_guard lk(mu_);
    st_.misses++;
    return std::nullopt;
  };
  if (!f) return miss();
  char magic[8];
  uint64_t klen = 0, n = 0;
  if (!f.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0 || !f.read(reinterpret_cast<char*>(&klen), 8) ||
      klen != key.size())
    return miss();
  std::string stored(klen, '\0');
  if (!f.read(stored.data(), std::streamsize(klen)) || stored != key || !f.read(reinterpret_cast<char*>(&n), 8))
    return miss();
  std::vector<uint8_t> out;
  std::error_code ec;
  if (n != fs::file_size(path, ec) - 24 - klen) return miss();  // truncated or overlong: damaged
  out.resize(n);
  if (n && !f.read(reinterpret_cast<char*>(out.data()), std::streamsize(n))) return miss();
  std::lock_guard lk(mu_);
  st_.hits++;
  touch_locked(name);
  return out;
}

void DiskChunkCache::put(const std::string& key, const std::vector<uint8_t>& bytes) {
  const uint64_t total = 24 + key.size() + bytes.size();
  if (total > capacity_) return;
  const std::string name = name_of(key), path = sub_path(dir_, name);
  std::string tmp;
  {
    std::lock_guard lk(mu_);
    if (items_.count(name)) return;
    tmp = (fs::path(dir_) / "tmp" / (std::to_string(::getpid()) + "." + std::to_string(tmp_seq_++))).string();
  }
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  {
    std::ofstream f(tmp, std::ios::binary);
    uint64_t klen = key.size(), n = bytes.size();
    f.write(kMagic, 8).write(reinterpret_cast<const char*>(&klen), 8).write(key.data(), std::streamsize(klen));
    f.write(reinterpret_cast<const char*>(&n), 8).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(n));
    if (!f.flush()) {
      fs::remove(tmp, ec);
      return;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    fs::remove(tmp, ec);
    return;
  }
  std::lock_guard lk(mu_);
  if (items_.count(name)) return;  // another thread wrote the same entry meanwhile
  lru_.push_front(name);
  items_[name] = {total, lru_.begin()};
  st_.bytes += total;
  evict_locked();
}

DiskChunkCache::Stats DiskChunkCache::stats() const {
  std::lock_guard lk(mu_);
  Stats s = st_;
  s.capacity = capacity_;
  return s;
}

std::shared_ptr<DiskChunkCache> DiskChunkCache::from_env() {
  const char* dir = std::getenv("GRIDLEAP_CHUNK_CACHE");
  if (!dir || !*dir) return nullptr;
  uint64_t mb = 1024;
  if (const char* m = std::getenv("GRIDLEAP_CHUNK_CACHE_MB")) {
    char* end = nullptr;
    unsigned long long v = std::strtoull(m, &end, 10);
    if (!*m || *end || v == 0) throw UsageError(std::string("GRIDLEAP_CHUNK_CACHE_MB: '") + m + "' is not a positive number of MiB");
    mb = v;
  }
  static std::mutex mu;
  // Kept for the process's life, so its figures add up across the sources that come and go.
  static std::map<std::string, std::shared_ptr<DiskChunkCache>> caches;
  std::lock_guard lk(mu);
  std::string key = fs::absolute(dir).lexically_normal().string();
  if (auto c = caches[key]) return c;
  auto c = std::make_shared<DiskChunkCache>(key, mb << 20);
  caches[key] = c;
  return c;
}

namespace {

class CachedObjectStore : public ObjectStore {
 public:
  CachedObjectStore(std::unique_ptr<ObjectStore> inner, std::shared_ptr<DiskChunkCache> cache, std::string fp)
      : inner_(std::move(inner)), cache_(std::move(cache)), fp_(std::move(fp)) {}

  std::optional<std::vector<uint8_t>> get(const std::string& key) override {
    const std::string k = fp_ + "\n" + key;
    if (auto hit = cache_->get(k)) return std::move(*hit);
    auto got = inner_->get(key);
    if (got) cache_->put(k, *got);
    return got;
  }
  std::vector<uint8_t> get_range(const std::string& key, uint64_t offset, uint64_t length) override {
    const std::string k = range_key(key, offset, length);
    if (auto hit = cache_->get(k)) return std::move(*hit);
    auto got = inner_->get_range(key, offset, length);
    cache_->put(k, got);
    return got;
  }
  std::vector<std::vector<uint8_t>> get_ranges(const std::string& key, const std::vector<Range>& ranges,
                                               uint64_t max_gap) override {
    std::vector<std::vector<uint8_t>> out(ranges.size());
    std::vector<Range> missing;
    std::vector<size_t> where;
    for (size_t i = 0; i < ranges.size(); ++i) {
      if (auto hit = cache_->get(range_key(key, ranges[i].offset, ranges[i].length))) {
        out[i] = std::move(*hit);
      } else {
        missing.push_back(ranges[i]);
        where.push_back(i);
      }
    }
    if (missing.empty()) return out;
    // What is still missing goes out together, so the transport coalesces it as before.
    auto got = inner_->get_ranges(key, missing, max_gap);
    for (size_t j = 0; j < got.size(); ++j) {
      cache_->put(range_key(key, missing[j].offset, missing[j].length), got[j]);
      out[where[j]] = std::move(got[j]);
    }
    return out;
  }
  // A shard's size locates its index: kept too, so a cached shard needs no request at all.
  uint64_t size(const std::string& key) override {
    const std::string k = fp_ + "\n" + key + "#size";
    uint64_t n = 0;
    if (auto hit = cache_->get(k); hit && hit->size() == 8) {
      std::memcpy(&n, hit->data(), 8);
      return n;
    }
    n = inner_->size(key);
    std::vector<uint8_t> b(8);
    std::memcpy(b.data(), &n, 8);
    cache_->put(k, b);
    return n;
  }
  std::string url(const std::string& key) const override { return inner_->url(key); }
  TransportStats stats() const override { return inner_->stats(); }

 private:
  std::string range_key(const std::string& key, uint64_t offset, uint64_t length) const {
    return fp_ + "\n" + key + "@" + std::to_string(offset) + "+" + std::to_string(length);
  }
  std::unique_ptr<ObjectStore> inner_;
  std::shared_ptr<DiskChunkCache> cache_;
  std::string fp_;
};

}  // namespace

std::unique_ptr<ObjectStore> with_chunk_cache(std::unique_ptr<ObjectStore> inner, std::shared_ptr<DiskChunkCache> cache,
                                              const std::string& fingerprint) {
  if (!cache || !is_remote_url(inner->url(""))) return inner;
  return std::make_unique<CachedObjectStore>(std::move(inner), std::move(cache), fingerprint);
}

}  // namespace gridleap
