#include "render/reference_brick_cache.h"

#include <algorithm>
#include <exception>
#include <utility>

#include "core/dtype.h"
#include "core/levels.h"

namespace gridleap::reference {

BrickCache::BrickCache(std::shared_ptr<BrickSource> src, int b, uint64_t max_bytes)
    : src_(std::move(src)), b_(b), edge_(b + 2 * kGhost) {
  const auto& info = src_->info();
  uint64_t offset = 0;
  for (const LevelDesc& l : info.levels) {
    Dims3 g = brick_grid(l.dims, b);
    grids_.push_back(g);
    offsets_.push_back(offset);
    offset += uint64_t(g[0] * g[1] * g[2]);
  }
  if (grids_.empty()) {  // a source without a level table: level 0 only
    grids_.push_back(brick_grid(info.dims, b));
    offsets_.push_back(0);
  }
  brick_bytes_ = uint64_t(edge_) * edge_ * edge_ * sizeof(float);
  max_entries_ = std::max<uint64_t>(1, max_bytes / brick_bytes_);
}

BrickPtr BrickCache::get(int level, int64_t bx, int64_t by, int64_t bz) {
  const Dims3& g = grids_[size_t(level)];
  uint64_t key = offsets_[size_t(level)] + uint64_t(bx + g[0] * (by + g[1] * bz));
  std::promise<BrickPtr> prom;
  std::shared_future<BrickPtr> fut;
  uint64_t id = 0;
  {
    std::lock_guard<std::mutex> lk(mu_);
    touched_.insert(key);
    auto it = map_.find(key);
    if (it != map_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      fut = it->second.fut;
    } else {
      id = ++next_id_;
      fut = prom.get_future().share();
      lru_.push_front(key);
      map_.emplace(key, Entry{fut, lru_.begin(), id});
      // Holders of an evicted brick keep it alive through their shared_ptr.
      while (map_.size() > max_entries_) {
        map_.erase(lru_.back());
        lru_.pop_back();
      }
      ++loaded_;
    }
  }
  if (id != 0) {
    try {
      auto br = std::make_shared<Brick>();
      const auto& info = src_->info();
      size_t n = size_t(edge_) * edge_ * edge_;
      std::vector<uint8_t> raw(n * dtype_size(info.dtype));
      src_->read_brick(level, {bx, by, bz}, b_, kGhost, raw.data());
      br->v.resize(n);
      for (size_t i = 0; i < n; ++i) br->v[i] = float(load_voxel(raw.data(), info.dtype, i));
      prom.set_value(std::move(br));
    } catch (...) {
      prom.set_exception(std::current_exception());
      // Forget the failed read so a later frame tries again.
      std::lock_guard<std::mutex> lk(mu_);
      auto it = map_.find(key);
      if (it != map_.end() && it->second.id == id) {
        lru_.erase(it->second.lru);
        map_.erase(it);
      }
    }
  }
  return fut.get();
}

void BrickCache::take_counts(uint64_t* touched, uint64_t* loaded) {
  std::lock_guard<std::mutex> lk(mu_);
  *touched = touched_.size();
  *loaded = loaded_;
  touched_.clear();
  loaded_ = 0;
}

}  // namespace gridleap::reference
