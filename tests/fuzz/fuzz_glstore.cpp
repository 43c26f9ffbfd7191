// .glstore files: prelude, JSON header, bricks, index, footer (docs/store-format.md), opened as
// the server and the CLI open them (StoreSource) and every disk brick read and decoded, then one
// render brick assembled from them. The first byte's bit 0 asks the harness to make the header,
// index and brick checksums right before writing the file, so mutations reach the parsers behind
// the checks instead of stopping at the first crc.
#include <cstring>

#include "fuzz_util.h"
#include "store/store.h"
#include "store/store_format.h"

namespace {

using namespace gridleap::store;

void fix_checksums(std::vector<uint8_t>& f) {
  if (f.size() < kPreludeBytes + kFooterBytes) return;
  uint32_t cap;
  std::memcpy(&cap, f.data() + 12, 4);
  Footer foot;
  if (!decode_footer(f.data() + f.size() - kFooterBytes, foot)) return;
  size_t index_end = f.size() - kFooterBytes;
  if (kPreludeBytes + uint64_t(cap) > f.size() || foot.index_offset > index_end ||
      (index_end - foot.index_offset) / kEntryBytes < foot.entries)
    return;
  foot.header_crc = crc32_of(f.data() + kPreludeBytes, cap);
  for (uint64_t i = 0; i < foot.entries; ++i) {
    uint8_t* p = f.data() + foot.index_offset + i * kEntryBytes;
    IndexEntry e = decode_entry(p);
    if (e.offset <= foot.index_offset && foot.index_offset - e.offset >= e.csize) {
      e.crc = crc32_of(f.data() + e.offset, e.csize);
      encode_entry(e, p);
    }
  }
  foot.index_crc = crc32_of(f.data() + foot.index_offset, foot.entries * kEntryBytes);
  encode_footer(foot, f.data() + f.size() - kFooterBytes);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  using namespace gridleap::fuzz;
  if (n < 1) return 0;
  clear_scratch();
  std::vector<uint8_t> file(data + 1, data + n);
  if (data[0] & 1) fix_checksums(file);
  std::string path = write_scratch("input.glstore", file.data(), file.size());
  expect_errors_only([&] {
    StoreSource src(path, 1 << 20);
    const Store& s = src.store();
    size_t budget = size_t(64) << 20;
    for (size_t i = 0; i < s.entries().size() && i < 256; ++i) {
      Dims3 d = s.stored_dims(int(s.entries()[i].level), {s.entries()[i].pos[0], s.entries()[i].pos[1],
                                                           s.entries()[i].pos[2]});
      size_t bytes = size_t(d[0] * d[1] * d[2]) * dtype_size(s.header().vol.dtype);
      if (bytes > budget) break;
      budget -= bytes;
      s.read_brick(i);
    }
    // A render brick of 8 voxels with a ghost of 1 at the origin of the finest level.
    const SourceInfo& info = src.info();
    std::vector<uint8_t> out(size_t(10 * 10 * 10) * dtype_size(info.dtype));
    src.read_brick(0, {0, 0, 0}, 8, 1, out.data());
  });
  return 0;
}
