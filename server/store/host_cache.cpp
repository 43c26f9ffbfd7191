#include "store/host_cache.h"

#include "core/error.h"

namespace gridleap {

HostCache::HostCache(uint64_t capacity_bytes) : capacity_(capacity_bytes) {}

HostCache::Value HostCache::get(uint64_t key, const std::function<Value()>& load) {
  std::promise<Value> promise;
  {
    std::unique_lock<std::mutex> lk(mu_);
    if (auto it = map_.find(key); it != map_.end()) {
      ++hits_;
      lru_.splice(lru_.begin(), lru_, it->second);
      return it->second->value;
    }
    if (auto it = loading_.find(key); it != loading_.end()) {
      ++hits_;  // served without a second load
      auto fut = it->second;
      lk.unlock();
      return fut.get();
    }
    ++misses_;
    loading_.emplace(key, promise.get_future().share());
  }
  Value v;
  try {
    v = load();
  } catch (...) {
    std::lock_guard<std::mutex> lk(mu_);
    loading_.erase(key);
    promise.set_exception(std::current_exception());
    throw;
  }
  {
    std::lock_guard<std::mutex> lk(mu_);
    loading_.erase(key);
    insert_locked(key, v);
  }
  promise.set_value(v);
  return v;
}

void HostCache::insert_locked(uint64_t key, const Value& v) {
  uint64_t sz = v ? v->size() : 0;
  if (sz > capacity_) return;
  lru_.push_front({key, v});
  map_[key] = lru_.begin();
  bytes_ += sz;
  evict_locked();
}

void HostCache::load_many(const std::vector<uint64_t>& keys,
                          const std::function<std::vector<Value>(const std::vector<uint64_t>&)>& load) {
  std::vector<uint64_t> claimed;
  std::vector<std::promise<Value>> promises;
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (uint64_t k : keys) {
      if (map_.count(k) || loading_.count(k)) continue;
      claimed.push_back(k);
      promises.emplace_back();
      loading_.emplace(k, promises.back().get_future().share());
      ++misses_;
    }
  }
  if (claimed.empty()) return;
  std::vector<Value> vals;
  try {
    vals = load(claimed);
    GL_CHECK(vals.size() == claimed.size());
  } catch (...) {
    std::lock_guard<std::mutex> lk(mu_);
    for (size_t i = 0; i < claimed.size(); ++i) {
      loading_.erase(claimed[i]);
      promises[i].set_exception(std::current_exception());
    }
    throw;
  }
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (size_t i = 0; i < claimed.size(); ++i) {
      loading_.erase(claimed[i]);
      insert_locked(claimed[i], vals[i]);
    }
  }
  for (size_t i = 0; i < claimed.size(); ++i) promises[i].set_value(vals[i]);
}

void HostCache::evict_locked() {
  while (bytes_ > capacity_ && !lru_.empty()) {
    auto& e = lru_.back();
    bytes_ -= e.value ? e.value->size() : 0;
    map_.erase(e.key);
    lru_.pop_back();
    ++evictions_;
  }
}

bool HostCache::contains(uint64_t key) const {
  std::lock_guard<std::mutex> lk(mu_);
  return map_.count(key) != 0;
}

CacheStats HostCache::stats() const {
  std::lock_guard<std::mutex> lk(mu_);
  CacheStats s;
  s.hits = hits_;
  s.misses = misses_;
  s.evictions = evictions_;
  s.bytes = bytes_;
  s.capacity = capacity_;
  s.entries = map_.size();
  return s;
}

void HostCache::clear() {
  std::lock_guard<std::mutex> lk(mu_);
  lru_.clear();
  map_.clear();
  bytes_ = 0;
}

}  // namespace gridleap
