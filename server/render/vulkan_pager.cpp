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
  sync_pool();
  pool_->slots_lru().begin_round(2ull * pool_->next_pass_mark() + 2);
  page_in(idx, ignored, true);
}

void VulkanRenderer::map_slot(uint32_t s, uint32_t i) {
  uint32_t* pt = pages();
  auto r = pool_->range(s);
  learned_[i] = r;
  if (have_tf_ && cls_.empty(r[0], r[1])) {
    pt[i] = gpu::PT_EMPTY;
    return;
  }
  pt[i] = resident_word(s);
  mine_[s] = i;
}

void VulkanRenderer::sync_pool() {
  uint32_t* pt = pages();
  BrickPool& lru = pool_->slots_lru();
  std::vector<uint32_t> fresh;
  for (uint32_t s = 0; s < pool_->slots(); ++s) {
    uint64_t g = pool_->generation(s);
    if (g == seen_[s]) continue;
    seen_[s] = g;
    if (mine_[s] != BrickPool::kNone) {
      pt[mine_[s]] = gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY;
      mine_[s] = BrickPool::kNone;
    }
    uint64_t k = lru.brick_of(s);
    if (k == BrickPool::kNoKey || DevicePool::source_of(k) != source_id_) continue;
    uint32_t i = DevicePool::brick_of_key(k);
    if (flag_of(pt[i]) != gpu::PT_MISSING) continue;
    map_slot(s, i);
    if (mine_[s] == i) fresh.push_back(s);
  }
  workers_.parallel_for(fresh.size(), [&](size_t j) { write_cell_bits(fresh[j]); });
}

// Reads bricks (page indices) on the workers into the pool's staging slots 0..n-1, as the pool
// stores them (int16 shifted to uint16, corner records for the texel buffer), with the value
// ranges of each brick and of its cells.
void VulkanRenderer::read_to_staging(const uint32_t* idx, size_t n, std::array<float, 2>* ranges, uint16_t* cellq) {
  uint8_t* stage = pool_->staging();
  workers_.parallel_for(n, [&](size_t j) {
    int L;
    Dims3 bk;
    GL_CHECK(layout_.decode(idx[j], &L, &bk));
    // The buffer pool's records are built from the brick read into a scratch buffer.
    std::vector<uint8_t> scratch(buffer_pool_ ? slot_bytes_ : 0);
    void* out = buffer_pool_ ? static_cast<void*>(scratch.data()) : stage + j * dev_slot_bytes_;
    src_->read_brick(L, bk, b_, int(gpu::GHOST), out);
    ranges[j] = brick_minmax(info_.dtype, out, slot_voxels_);
    cell_ranges(info_.dtype, out, S_, cb_, q_min_, q_scale_, cellq + j * ncells_ * 2);
    if (info_.dtype == DType::I16) {
      auto* v = static_cast<uint16_t*>(out);
      for (size_t q = 0; q < slot_voxels_; ++q) v[q] ^= 0x8000u;
    }
    if (buffer_pool_) expand_corners(vf_.bytes, out, S_, stage + j * dev_slot_bytes_);
  });
}

void VulkanRenderer::page_in(std::vector<uint32_t> indices, PassStats& ps, bool pin) {
  uint32_t* pt = pages();
  // Classify what we can without reading: known ranges make a missing brick empty at once.
  auto t_cls = Clock::now();
  std::vector<uint32_t> todo;
  for (uint32_t i : indices) {
    uint32_t w = pt[i];
    if (!pin && flag_of(w) != gpu::PT_MISSING) continue;
    // In the pool already (its other users loaded it): mapped, not read again.
    if (uint32_t have = pool_->find(DevicePool::key(source_id_, i)); have != BrickPool::kNone) {
      if (pin) {
        pool_->slots_lru().pin(have);
        pinned_.push_back(have);
      }
      map_slot(have, i);
      if (mine_[have] == i) write_cell_bits(have);
      continue;
    }
    if (!pin && have_tf_) {
      std::optional<std::array<double, 2>> r;
      if (auto it = learned_.find(i); it != learned_.end()) {
        r = std::array<double, 2>{it->second[0], it->second[1]};
      } else if (!(w & gpu::PT_MISSING_NONEMPTY)) {
        int L;
        Dims3 bk;
        if (layout_.decode(i, &L, &bk)) r = src_->brick_range(L, bk, b_, int(gpu::GHOST));
      }
      if (r && cls_.empty((*r)[0], (*r)[1])) {
        pt[i] = gpu::PT_EMPTY;
        continue;
      }
    }
    todo.push_back(i);
  }
  ps.classify_ms += ms_since(t_cls);
  if (todo.empty()) return;

  // Not cut to the free slots: bricks found empty once read take none, and on sparse data most
  // requests are such (reading stops below when the pool has no slot left).

  CacheStats c0 = src_->cache_stats();
  double read_wall = 0;
  const size_t staging_slots = pool_->staging_slots();
  for (size_t base = 0; base < todo.size(); base += staging_slots) {
    size_t n = std::min(staging_slots, todo.size() - base);
    std::vector<std::array<float, 2>> ranges(n);
    std::vector<uint16_t> cellq(n * ncells_ * 2);
    auto t_read = Clock::now();
    read_to_staging(todo.data() + base, n, ranges.data(), cellq.data());
    read_wall += ms_since(t_read);

    auto t_up = Clock::now();
    std::vector<std::pair<size_t, uint32_t>> copies;
    std::vector<std::pair<uint32_t, uint32_t>> words;
    std::vector<uint32_t> cells_todo;
    bool full = false;
    for (size_t j = 0; j < n; ++j) {
      uint32_t i = todo[base + j];
      learned_[i] = ranges[j];
      bool empty = have_tf_ && cls_.empty(ranges[j][0], ranges[j][1]);
      if (empty && !pin) {
        words.push_back({i, gpu::PT_EMPTY});
        continue;
      }
      uint64_t evicted = BrickPool::kNoKey;
      uint32_t slot = pool_->allocate(DevicePool::key(source_id_, i), &evicted);
      if (slot == BrickPool::kNone) {  // every slot left is needed by this pass
        full = true;
        continue;
      }
      // The slot's last brick: this renderer's page table lets go of it now, other renderers'
      // when they see the slot's new generation (sync_pool).
      if (evicted != BrickPool::kNoKey) ++ps.bricks_evicted;
      if (mine_[slot] != BrickPool::kNone) {
        pt[mine_[slot]] = gpu::PT_MISSING | gpu::PT_MISSING_NONEMPTY;
        mine_[slot] = BrickPool::kNone;
      }
      if (pin) {
        pool_->slots_lru().pin(slot);
        pinned_.push_back(slot);
      }
      pool_->set_contents(slot, ranges[j], cellq.data() + j * ncells_ * 2);
      seen_[slot] = pool_->generation(slot);
      copies.push_back({j, slot});
      if (!empty) {
        mine_[slot] = i;
        cells_todo.push_back(slot);
      }
      words.push_back({i, empty ? gpu::PT_EMPTY : resident_word(slot)});
      ++ps.bricks_loaded;
    }
    pool_->upload(copies);
    for (uint32_t slot : cells_todo) write_cell_bits(slot);
    for (auto [i, w] : words) pt[i] = w;
    ps.upload_ms += ms_since(t_up);
    if (full) break;
  }
  CacheStats c1 = src_->cache_stats();
  ps.cache_hits += c1.hits - c0.hits;
  ps.cache_misses += c1.misses - c0.misses;
  double io = c1.io_ms - c0.io_ms, dec = c1.decompress_ms - c0.decompress_ms;
  if (io > 0 || dec > 0) {
    ps.io_ms += io;
    ps.decompress_ms += dec;
  } else {
    ps.io_ms += read_wall;  // procedural sources: generating is their I/O
  }
}

}  // namespace gridleap::vkr
