#include "render/empty_radius.h"

#include <algorithm>
#include <cstdlib>

#include "core/error.h"

namespace gridleap {

std::vector<uint8_t> empty_radius(const std::vector<uint8_t>& visible, int n, uint8_t cap) {
  const size_t count = size_t(n) * size_t(n) * size_t(n);
  GL_CHECK(visible.size() == count);
  std::vector<uint8_t> d(count), e(count);
  for (size_t c = 0; c < count; ++c) d[c] = visible[c] ? 0 : cap;
  // The L-infinity distance transform is separable: along one axis at a time,
  // e(i) = min over j of max(|i - j|, d(j)).
  auto pass = [&](size_t stride) {
    for (size_t c = 0; c < count; ++c) {
      int i = int((c / stride) % size_t(n));
      size_t base = c - size_t(i) * stride;
      uint8_t best = cap;
      for (int j = 0; j < n && best > 0; ++j) {
        int dist = std::min(std::abs(i - j), int(cap));
        best = std::min(best, std::max(uint8_t(dist), d[base + size_t(j) * stride]));
      }
      e[c] = best;
    }
    d.swap(e);
  };
  pass(1);
  pass(size_t(n));
  pass(size_t(n) * size_t(n));
  return d;
}

}  // namespace gridleap
