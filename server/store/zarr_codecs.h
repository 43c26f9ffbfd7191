#pragma once
// Zarr codec chains: a stored chunk's bytes to its array (C order, native dtype in host byte
// order) and back. `where` names the chunk in every error (its URL).
#include <cstdint>
#include <string>
#include <vector>

#include "store/zarr_metadata.h"

namespace gridleap::zarr {

uint32_t crc32c(const uint8_t* data, size_t n);

// The array of `shape` that `stored` encodes; Error naming `where` on undecodable, truncated or
// checksum-failing bytes.
std::vector<uint8_t> decode_chunk(const CodecChain& chain, std::vector<uint8_t> stored,
                                  const std::vector<int64_t>& shape, DType dtype, const std::string& where);

// The stored bytes of `array` (shape, C order, host byte order). blosc uses lz4 with byte
// shuffle; zstd level 3; gzip level 6.
std::vector<uint8_t> encode_chunk(const CodecChain& chain, const uint8_t* array, const std::vector<int64_t>& shape,
                                  DType dtype);

// Encoded size of a shard index of n inner chunks, and its (offset, nbytes) pairs.
size_t shard_index_bytes(const Sharding& s, size_t n);
std::vector<uint64_t> decode_shard_index(const Sharding& s, std::vector<uint8_t> stored, size_t n,
                                         const std::string& where);
std::vector<uint8_t> encode_shard_index(const Sharding& s, const std::vector<uint64_t>& pairs);

}  // namespace gridleap::zarr
