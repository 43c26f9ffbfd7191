#pragma once
// The on-disk layout of a .glstore file (docs/store-format.md) and the codecs of its bricks.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/volume.h"

namespace gridleap::store {

inline constexpr char kMagic[8] = {'G', 'L', 'S', 'T', 'O', 'R', 'E', '\0'};
inline constexpr char kEndMagic[8] = {'G', 'L', 'S', 'T', 'E', 'N', 'D', '\n'};
inline constexpr uint32_t kVersion = 1;
inline constexpr size_t kPreludeBytes = 16;  // magic, version, header capacity
inline constexpr size_t kEntryBytes = 48;
inline constexpr size_t kFooterBytes = 40;

enum class Codec : uint8_t { None, LZ4, Zstd };
Codec parse_codec(const std::string& name);  // UsageError on an unknown name
const char* codec_name(Codec c);

// One disk brick as the index records it.
struct IndexEntry {
  uint32_t level = 0;
  std::array<uint32_t, 3> pos{};  // brick grid position within the level
  uint64_t offset = 0;            // of the compressed bytes, from the start of the file
  uint32_t csize = 0;             // compressed bytes
  uint32_t crc = 0;               // zlib crc32 of the compressed bytes
  double vmin = 0, vmax = 0;      // over the stored voxels, ghosts included
};

struct Footer {
  uint64_t index_offset = 0, entries = 0;
  uint32_t index_crc = 0, header_crc = 0;
};

// What the JSON header holds.
struct Header {
  VolumeInfo vol;
  int64_t brick = 64, ghost = 1;
  Codec codec = Codec::LZ4;
  std::vector<LevelDesc> levels;
};

std::string header_to_json(const Header& h);
Header header_from_json(const std::string& text, const std::string& where);

void encode_entry(const IndexEntry& e, uint8_t* out);  // kEntryBytes, little-endian
IndexEntry decode_entry(const uint8_t* in);
void encode_footer(const Footer& f, uint8_t* out);     // kFooterBytes
// False when the end magic is missing (a truncated or foreign file).
bool decode_footer(const uint8_t* in, Footer& f);

uint32_t crc32_of(const void* data, size_t n);

// Appends the compressed form of raw to out (out is cleared first).
void compress(Codec c, const void* raw, size_t n, std::vector<uint8_t>& out);
// Decompresses exactly `raw_size` bytes; false on corrupt input.
bool decompress(Codec c, const void* in, size_t n, void* raw, size_t raw_size);

// Extent of disk brick `p` along an axis of length n (the last brick may be short).
inline int64_t brick_extent(int64_t n, int64_t B, int64_t p) { return std::min(B, n - p * B); }

}  // namespace gridleap::store
