#include "render/request_order.h"

#include <algorithm>
#include <functional>

namespace gridleap {

std::vector<uint32_t> request_order(const uint32_t* h, uint32_t size, uint64_t total) {
  auto collect = [&](uint32_t from, uint32_t to) {
    std::vector<uint32_t> v;
    for (uint32_t i = from; i < to; ++i)
      if (h[i] != 0 && h[i] - 1 < total) v.push_back(h[i] - 1);
    std::sort(v.begin(), v.end(), std::greater<uint32_t>());
    v.erase(std::unique(v.begin(), v.end()), v.end());
    return v;
  };
  std::vector<uint32_t> keys = collect(size, 2 * size);
  std::vector<uint32_t> firsts = keys;
  for (uint32_t k : collect(0, size))
    if (!std::binary_search(firsts.begin(), firsts.end(), k, std::greater<uint32_t>())) keys.push_back(k);
  return keys;
}

}  // namespace gridleap
