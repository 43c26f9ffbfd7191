// Paging of the Vulkan renderer: its bricks into the shared DevicePool and its page table.
// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include "render/vulkan_renderer_impl.h"

namespace gridleap::vkr {

void VulkanRenderer::load_coarsest() {
  int L = layout_.levels() - 1;
  const LevelLayout& l = layout_.level(L);
  std::vector<uint32_t> idx;
  for (int64_t z = 0; z < l.grid[2]; ++z)
    for (int64_t y = 0; y < l.grid[1]; ++y)
      for (int64_t x = 0; x < l.grid[0]; ++x) idx.push_back(layout_.index(L, {x, y, z}));
  PassStats ignored;
  auto lk = pool_->lock();
  source_id_ = pool_->source_id(src_);
  pt_.set_source(source_id_);
  sync_pool();
  pool_->slots_lru().begin_round(2ull * pool_->next_pass_mark() + 2);
  page_in(idx, ignored, true);
}

bool VulkanRenderer::map_slot(uint32_t s, uint32_t i) {
  return pt_.map(s, i, pool_->range(s), tf_classify(), learned());
}

void VulkanRenderer::sync_pool() {
  std::vector<uint32_t> fresh = pt_.sync(pool_->slot_view(), tf_classify(), learned());
  workers_.parallel_for(fresh.size(), [&](size_t j) { write_cell_bits(fresh[j]); });
}

// Reads brick `i` as the pool stores it (int16 shifted to uint16, corner records for the texel
// buffer), with the value ranges of the brick and of its cells. Runs on the pager's threads and
// the workers: reads only what the constructor fixed and the classifier's atomic copy.
void VulkanRenderer::load_brick(uint32_t i, LoadedBrick& out, bool may_drop) const {
  int L;
  Dims3 bk;
  GL_CHECK(layout_.decode(i, &L, &bk));
  out.index = i;
  // Read into scratch memory: staging memory may be uncached for the host (write-combined), so
  // it is only written, once, in order.
  std::vector<uint8_t> vals(slot_bytes_);
  src_->read_brick(L, bk, b_, int(gpu::GHOST), vals.data());
  out.range = brick_minmax(info_.dtype, vals.data(), slot_voxels_);
  if (may_drop) {
    std::shared_ptr<const Classify> cls = load_cls_.load();
    if (cls && cls->empty(out.range[0], out.range[1])) return;
  }
  out.cells_q.resize(cell_words_.cells() * kCellRangeValues);
  cell_ranges(info_.dtype, vals.data(), S_, cell_words_.per_axis(), cell_words_.q_min(), cell_words_.q_scale(),
              out.cells_q.data());
  if (info_.dtype == DType::I16) {
    auto* v = reinterpret_cast<uint16_t*>(vals.data());
    for (size_t q = 0; q < slot_voxels_; ++q) v[q] ^= 0x8000u;
  }
  // Straight into a staging slot when one is free (the upload copies it from there); a brick
  // memory of its own otherwise, copied into staging when it is applied.
  out.staged = pool_->lease_staging(false);
  uint8_t* dst = out.staged ? out.staged->bytes() : (out.data.resize(dev_slot_bytes_), out.data.data());
  if (buffer_pool_) {
    expand_corners(vf_.bytes, vals.data(), S_, dst);
  } else {
    std::memcpy(dst, vals.data(), slot_bytes_);
  }
}

std::vector<uint32_t> VulkanRenderer::to_load(const std::vector<uint32_t>& indices, PassStats& ps, bool pin) {
  // Classify what we can without reading: known ranges make a missing brick empty at once.
  auto t_cls = Clock::now();
  std::vector<uint32_t> todo;
  for (uint32_t i : indices) {
    uint32_t w = pt_[i];
    if (!pin && !pt_.missing(i)) continue;
    // In the pool already (its other users loaded it): mapped, not read again.
    if (uint32_t have = pool_->find(BrickPool::key(source_id_, i)); have != BrickPool::kNone) {
      if (pin) {
        pool_->slots_lru().pin(have);
        pinned_.push_back(have);
      }
      if (map_slot(have, i)) write_cell_bits(have);
      continue;
    }
    if (!pin && have_tf_) {
      std::optional<std::array<double, 2>> r;
      if (auto it = learned().find(i); it != learned().end()) {
        r = std::array<double, 2>{it->second[0], it->second[1]};
      } else if (!(w & gpu::PT_MISSING_NONEMPTY)) {
        int L;
        Dims3 bk;
        if (layout_.decode(i, &L, &bk)) r = src_->brick_range(L, bk, b_, int(gpu::GHOST));
      }
      if (r && cls_.empty((*r)[0], (*r)[1])) {
        pt_.set(i, gpu::PT_EMPTY);
        continue;
      }
    }
    todo.push_back(i);
  }
  ps.classify_ms += ms_since(t_cls);
  return todo;
}

void VulkanRenderer::fetch_ahead(const std::vector<uint32_t>& indices) const {
  std::vector<std::pair<int, Dims3>> bricks;
  for (uint32_t i : indices) {
    int L;
    Dims3 bk;
    if (layout_.decode(i, &L, &bk)) bricks.push_back({L, bk});
  }
  src_->fetch_ahead(bricks, b_, int(gpu::GHOST));
}

void VulkanRenderer::page_in(std::vector<uint32_t> indices, PassStats& ps, bool pin) {
  std::vector<uint32_t> todo = to_load(indices, ps, pin);
  std::vector<LoadedBrick> bricks(todo.size());
  auto t_read = Clock::now();
  if (todo.size() > 1) fetch_ahead(todo);
  workers_.parallel_for(todo.size(), [&](size_t j) { load_brick(todo[j], bricks[j], false); });
  ps.load_ms += ms_since(t_read);
  apply_loaded(bricks, ps, pin);
}

void VulkanRenderer::apply_loaded(std::vector<LoadedBrick>& bricks, PassStats& ps, bool pin) {
  if (bricks.empty()) return;
  // Not cut to the free slots: bricks found empty once read take none, and on sparse data most
  // loads are such (applying stops below when the pool has no slot left).
  auto t_up = Clock::now();
  std::vector<std::pair<std::unique_ptr<BrickBytes>, uint32_t>> copies;
  std::vector<std::pair<uint32_t, uint32_t>> words;
  std::vector<uint32_t> cells_todo;
  bool full = false;
  // The batch so far goes to the device, its page-table words and cell bits with it.
  auto flush = [&] {
    pool_->upload(std::move(copies));
    copies.clear();
    workers_.parallel_for(cells_todo.size(), [&](size_t j) { write_cell_bits(cells_todo[j]); });
    for (auto [i, w] : words) pt_.set(i, w);
    cells_todo.clear();
    words.clear();
  };
  for (LoadedBrick& lb : bricks) {
    uint32_t i = lb.index;
    learned()[i] = lb.range;
    // Loaded for an earlier frame or TF, and resident or classified since: nothing to do.
    if (!pin && !pt_.missing(i)) continue;
    if (uint32_t have = pool_->find(BrickPool::key(source_id_, i)); !pin && have != BrickPool::kNone) {
      if (map_slot(have, i)) cells_todo.push_back(have);
      continue;
    }
    bool empty = have_tf_ && cls_.empty(lb.range[0], lb.range[1]);
    if (!lb.has_data()) {  // empty under the TF it was loaded with; a newer TF asks again
      if (empty) words.push_back({i, gpu::PT_EMPTY});
      continue;
    }
    if (empty && !pin) {
      words.push_back({i, gpu::PT_EMPTY});
      continue;
    }
    if (full) continue;
    uint64_t evicted = BrickPool::kNoKey;
    uint32_t slot = pool_->allocate(BrickPool::key(source_id_, i), &evicted);
    if (slot == BrickPool::kNone) {  // every slot left is needed by this pass
      full = true;
      continue;
    }
    if (evicted != BrickPool::kNoKey) ++ps.bricks_evicted;
    std::unique_ptr<BrickBytes> stage = std::move(lb.staged);
    if (!stage) {  // loaded when no staging slot was free: copied into one of the reserve
      stage = pool_->lease_staging(true);
      if (!stage) {
        flush();
        pool_->finish_uploads();
        stage = pool_->lease_staging(true);
      }
      GL_CHECK(stage);  // the reserve is free once no upload is in flight
      std::memcpy(stage->bytes(), lb.data.data(), dev_slot_bytes_);
    }
    if (pin) {
      pool_->slots_lru().pin(slot);
      pinned_.push_back(slot);
    }
    pool_->set_contents(slot, lb.range, lb.cells_q.data());
    // The slot's last brick: this renderer's page table lets go of it now, other renderers'
    // when they see the slot's new generation (sync_pool).
    pt_.fill(slot, i, pool_->generation(slot), !empty);
    copies.push_back({std::move(stage), slot});
    if (!empty) cells_todo.push_back(slot);
    words.push_back({i, empty ? gpu::PT_EMPTY : PageTable::resident_word(slot)});
    ++ps.bricks_loaded;
  }
  flush();
  ps.upload_ms += ms_since(t_up);
}

void VulkanRenderer::wait_for_pager(bool first_pass) {
  if (!pager_ || pager_->idle()) return;
  int wait = cfg_.page_wait_ms;
  if (wait < 0) {
    pager_->wait_idle(std::chrono::milliseconds(-1));
    return;
  }
  // A frame's first pass shows what is resident at once (a moving camera's frame never waits
  // for the disk); later passes wait for their bricks as long as the last raycast took, so
  // that loading overlaps raycasting and, where both share the cores, still gets half the time.
  if (first_pass) return;
  // After a preview (reset_rays_: the next pass starts its rays afresh), for every brick it
  // asked for: its 1/64 of the rays asked for what the frame needs, and a full-size pass that
  // meets them missing costs more than the wait (a third pass redoes its unfinished rays).
  if (reset_rays_) {
    pager_->wait_idle(std::chrono::milliseconds(wait));
    return;
  }
  double bound = std::min(double(wait), std::max(1.0, last_raycast_ms_));
  pager_->wait_idle(std::chrono::milliseconds(int64_t(bound)));
}

void VulkanRenderer::take_loaded(PassStats& ps) {
  if (!pager_) return;
  std::vector<LoadedBrick> got;
  try {
    got = pager_->take(std::numeric_limits<size_t>::max());
  } catch (...) {
    update_claims();
    throw;
  }
  // Applied most wanted first (the order of the last request), not in the order the loaders
  // finished: when the pool cannot take them all, which ones it takes must not depend on timing
  // (a tiny pool otherwise took whichever bricks finished first and could cycle for hundreds of
  // passes instead of converging in a dozen).
  auto rank = [&](uint32_t i) {
    auto it = request_rank_.find(i);
    return it == request_rank_.end() ? std::numeric_limits<size_t>::max() : it->second;
  };
  std::stable_sort(got.begin(), got.end(), [&](const LoadedBrick& a, const LoadedBrick& b) { return rank(a.index) < rank(b.index); });
  pool_->reclaim_staging();  // for the loads to come
  apply_loaded(got, ps, false);
  account_loading(ps);
  if (!got.empty()) update_claims();
}

void VulkanRenderer::account_loading(PassStats& ps) {
  CacheStats c = src_->cache_stats();
  PagerStats pg = pager_->stats();
  ps.cache_hits += c.hits - cache_seen_.hits;
  ps.cache_misses += c.misses - cache_seen_.misses;
  double io = c.io_ms - cache_seen_.io_ms, dec = c.decompress_ms - cache_seen_.decompress_ms;
  double load = pg.load_ms - pager_seen_.load_ms;
  ps.load_ms += load;
  if (io > 0 || dec > 0) {
    ps.io_ms += io;
    ps.decompress_ms += dec;
  } else {
    ps.io_ms += load;  // procedural sources: generating is their I/O
  }
  cache_seen_ = c;
  pager_seen_ = pg;
}

void VulkanRenderer::request_bricks(const std::vector<uint32_t>& keys, PassStats& ps) {
  std::vector<uint32_t> todo = to_load(keys, ps, false);
  // A brick another renderer is loading is left to it: it shows up in the pool (sync_pool),
  // or this renderer's rays ask for it again.
  todo.erase(std::remove_if(todo.begin(), todo.end(),
                            [&](uint32_t i) { return pool_->claimed_by_other(claimant_, BrickPool::key(source_id_, i)); }),
             todo.end());
  pager_->request(todo);
  request_rank_.clear();
  for (size_t j = 0; j < todo.size(); ++j) request_rank_.emplace(todo[j], j);
  update_claims();
}

void VulkanRenderer::update_claims() {
  std::vector<uint64_t> claims;
  for (uint32_t i : pager_->pending_list()) claims.push_back(BrickPool::key(source_id_, i));
  pool_->set_claims(claimant_, claims);
}

}  // namespace gridleap::vkr
