#pragma once
// The order the pager loads a pass's requests in (design reference 5.3): the missing-brick hash
// table's second half holds the bricks where rays first lacked data, which go first, so that
// every pass moves some ray forward; then the rest. Within each part the largest page index
// first: coarse levels sit at the end of the page table, and a coarse brick unblocks more rays.
// CPU-only (tests need no GPU).
#include <cstdint>
#include <vector>

namespace gridleap {

// table: 2 * size words, 0 for an empty entry, else page index + 1. Entries past `total`
// (garbage) are ignored; each page index appears once in the result.
std::vector<uint32_t> request_order(const uint32_t* table, uint32_t size, uint64_t total);

}  // namespace gridleap
