// The pager's load order against a naive reading of its rule. No GPU.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "render/request_order.h"

namespace gridleap {
namespace {

TEST(RequestOrder, FirstMissesFirstThenTheRestEachCoarsestFirstAndOnce) {
  const uint32_t size = 64;
  const uint64_t total = 500;
  std::mt19937 rng(9);
  for (int t = 0; t < 200; ++t) {
    std::vector<uint32_t> table(2 * size, 0);
    for (auto& e : table)
      if (rng() % 3 == 0) e = 1 + rng() % 600;  // some past total: garbage to ignore
    std::vector<uint32_t> got = request_order(table.data(), size, total);
    std::set<uint32_t> first, rest;
    for (uint32_t i = 0; i < 2 * size; ++i)
      if (table[i] != 0 && table[i] - 1 < total) (i >= size ? first : rest).insert(table[i] - 1);
    std::vector<uint32_t> want(first.rbegin(), first.rend());
    for (auto it = rest.rbegin(); it != rest.rend(); ++it)
      if (!first.count(*it)) want.push_back(*it);
    ASSERT_EQ(got, want);
  }
}

}  // namespace
}  // namespace gridleap
