// ZarrSource's learnt value ranges of chunks kept across runs: with GRIDLEAP_RANGE_CACHE=DIR,
// in DIR under a name hashed from the image's URL and its levels' metadata (never in the image).
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "store/zarr_source.h"

namespace gridleap {

// The file is named by a hash of the image's URL and its levels' metadata, so another image, or
// this one rewritten with other shapes or codecs, does not read stale ranges.
std::string ZarrSource::metadata_id() const {
  std::string id = store_->url("");
  for (auto& a : ms_.levels) {
    id += "|" + a.path + ":" + std::to_string(a.zarr_format) + ":" + dtype_name(a.dtype);
    for (auto v : a.shape) id += "," + std::to_string(v);
    for (auto v : a.read_chunk_shape()) id += "," + std::to_string(v);
    for (auto& c : a.codecs.bytes_bytes) id += "," + c.name;
  }
  return id;
}

void ZarrSource::load_ranges() {
  const char* dir = std::getenv("GRIDLEAP_RANGE_CACHE");
  if (!dir || !*dir) return;
  std::string id = metadata_id();
  uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (unsigned char ch : id) h = (h ^ ch) * 1099511628211ull;
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.ranges", static_cast<unsigned long long>(h));
  range_file_ = (std::filesystem::path(dir) / name).string();
  std::ifstream f(range_file_, std::ios::binary);
  if (!f) return;
  // Per source level: its chunk count, then (lo, hi, known) per chunk; anything else is ignored.
  for (auto& level : ranges_) {
    uint64_t n = 0;
    if (!f.read(reinterpret_cast<char*>(&n), 8) || n != level.size()) return;
    std::vector<Range> in(level.size());
    for (auto& r : in) {
      uint8_t known = 0;
      f.read(reinterpret_cast<char*>(&r.lo), 4).read(reinterpret_cast<char*>(&r.hi), 4).read(reinterpret_cast<char*>(&known), 1);
      r.known = known == 1;
    }
    if (!f) return;
    level = std::move(in);
  }
}

void ZarrSource::save_ranges() {
  std::lock_guard<std::mutex> lk(mu_);
  if (range_file_.empty() || !ranges_dirty_) return;
  std::filesystem::create_directories(std::filesystem::path(range_file_).parent_path());
  std::string tmp = range_file_ + "." + std::to_string(::getpid()) + ".partial";
  {
    std::ofstream f(tmp, std::ios::binary);
    for (int L = 0; L < source_levels(); ++L) {
      uint64_t n = ranges_[L].size();
      f.write(reinterpret_cast<const char*>(&n), 8);
      for (auto& r : ranges_[L]) {
        uint8_t known = r.known ? 1 : 0;
        f.write(reinterpret_cast<const char*>(&r.lo), 4).write(reinterpret_cast<const char*>(&r.hi), 4).write(reinterpret_cast<const char*>(&known), 1);
      }
    }
    if (!f) {
      std::filesystem::remove(tmp);
      return;
    }
  }
  std::filesystem::rename(tmp, range_file_);
  ranges_dirty_ = false;
}

}  // namespace gridleap
