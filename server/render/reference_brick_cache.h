#pragma once
// The reference renderer's bricks: read from the source on demand, with ghost voxels, as floats.
#include <cstdint>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "store/brick_source.h"

namespace gridleap::reference {

// Two ghost voxels: a trilinear sample at c needs floor(c) and floor(c)+1, and the central
// differences at c +- 1 reach one voxel further on each side; the brick is chosen by floor(c).
constexpr int kGhost = 2;

struct Brick {
  std::vector<float> v;  // (b + 2g)^3 values of one level, x fastest
};
using BrickPtr = std::shared_ptr<const Brick>;

// Render bricks of every level read on demand, shared by the row workers, bounded in bytes (LRU).
// A brick being read by one worker is waited for by the others rather than read twice.
class BrickCache {
 public:
  BrickCache(std::shared_ptr<BrickSource> src, int b, uint64_t max_bytes);

  int brick() const { return b_; }
  int edge() const { return edge_; }
  uint64_t brick_bytes() const { return brick_bytes_; }

  // Brick (bx, by, bz) of level `level`; rethrows the source's read error.
  BrickPtr get(int level, int64_t bx, int64_t by, int64_t bz);

  // Bricks touched and read since the last call.
  void take_counts(uint64_t* touched, uint64_t* loaded);

 private:
  struct Entry {
    std::shared_future<BrickPtr> fut;
    std::list<uint64_t>::iterator lru;
    uint64_t id;
  };
  std::shared_ptr<BrickSource> src_;
  int b_, edge_;
  std::vector<Dims3> grids_;
  std::vector<uint64_t> offsets_;  // first key of each level
  uint64_t brick_bytes_ = 0, max_entries_ = 1;
  std::mutex mu_;
  std::unordered_map<uint64_t, Entry> map_;
  std::list<uint64_t> lru_;
  std::unordered_set<uint64_t> touched_;
  uint64_t loaded_ = 0, next_id_ = 0;
};

}  // namespace gridleap::reference
