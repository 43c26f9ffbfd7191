#pragma once
// The level of detail each sample asks for (rendering model section 12), written once for the
// reference renderer, the Vulkan renderer's uniforms and its ray bounds: a sample at distance t
// takes the coarsest level L with delta_L <= pixel_error * phi(t), level 0 where none is that
// fine (or everywhere at full resolution). delta_L comes from store/level_step (2^L delta for
// the levels of section 2, the smallest voxel edge of a level a source brings).
//
// Sample placement at coarse levels: level L's samples sit on the level-0 grid of section 5,
// t_k = t0 + (k + 0.5) Delta, at the k that are multiples of 2^e_L, with 2^e_L the largest
// power of two not above delta_L / delta (and e_L <= L); a ray's samples are exactly the k
// with k a multiple of 2^e of the level at t_k. So both renderers take the same samples
// whatever bricks, leaps or level boundaries lie between them, and opacity is corrected for
// the spacing 2^e_L Delta.
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "render/frame_renderer.h"
#include "store/brick_source.h"

namespace gridleap {

class LevelChoice {
 public:
  // A slice (p.modes.slice) chooses as the orthographic view of its plane, whatever cam is.
  LevelChoice(const SourceInfo& info, const Camera& cam, const FrameParams& p);

  int levels() const { return int(from_.size()); }
  // The level the rule gives at distance t along the ray.
  int level_at(double t) const;
  // From which t the rule picks level L when no coarser level applies (0 for level 0, +inf
  // for a level never chosen). Level L applies over [from(L), from(L + 1)).
  double from(int L) const { return from_[size_t(L)]; }
  // Where level L stops being the rule's choice (+inf for the last level).
  double until(int L) const;
  // The stride exponent e_L: level L's samples are 2^e_L level-0 steps apart.
  int stride_log2(int L) const { return stride_[size_t(L)]; }
  // The smallest k' >= k that is a sample of the ray (a multiple of 2^e of the level at t_k'),
  // given t(k) = t0 + (k + 0.5) Delta; sets *level to that sample's level.
  template <class TOf>
  uint64_t next_sample(uint64_t k, TOf t_of, int* level) const {
    int L = level_at(t_of(k));
    for (;;) {
      uint64_t m = uint64_t(1) << stride_[size_t(L)];
      k = (k + m - 1) / m * m;
      int L2 = level_at(t_of(k));
      if (L2 == L) break;
      L = L2;
    }
    *level = L;
    return k;
  }

 private:
  std::vector<double> from_;
  std::vector<int> stride_;
};

}  // namespace gridleap
