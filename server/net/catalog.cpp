#include "net/catalog.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/error.h"

namespace fs = std::filesystem;

namespace gridleap::net {

bool Catalog::valid_id(const std::string& id) {
  if (id.empty() || id.size() > 128) return false;
  if (!std::isalnum(static_cast<unsigned char>(id[0]))) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  });
}

Catalog::Catalog(std::string data_dir, std::vector<std::string> procedural, uint64_t cache_bytes)
    : data_dir_(std::move(data_dir)), cache_bytes_(cache_bytes) {
  for (auto& spec : procedural) {
    const std::string pre = "procedural:";
    if (spec.rfind(pre, 0) != 0) throw UsageError("--procedural: '" + spec + "' is not procedural:NAME?...");
    std::string id = spec.substr(pre.size(), spec.find('?') - pre.size());
    if (!valid_id(id)) throw UsageError("--procedural: bad name in '" + spec + "'");
    procedural_[id] = spec;
  }
  if (!data_dir_.empty() && !fs::is_directory(data_dir_))
    throw UsageError("--data: '" + data_dir_ + "' is not a folder");
  std::lock_guard lk(mu_);
  rescan_locked();
}

void Catalog::rescan_locked() {
  std::map<std::string, std::string> specs = procedural_;
  if (!data_dir_.empty()) {
    std::error_code ec;
    for (auto& e : fs::directory_iterator(data_dir_, ec)) {
      if (e.path().extension() != ".glstore") continue;
      std::string id = e.path().stem().string();
      if (!valid_id(id) || procedural_.count(id)) continue;  // procedural names win
      specs[id] = e.path().string();
    }
  }
  // A store that went away closes once its sessions let go of it.
  for (auto it = open_.begin(); it != open_.end();)
    if (!specs.count(it->first) || specs[it->first] != it->second->info().spec) {
      histograms_.erase(it->first);
      it = open_.erase(it);
    } else {
      ++it;
    }
  specs_ = std::move(specs);
}

std::vector<std::string> Catalog::ids() {
  std::lock_guard lk(mu_);
  rescan_locked();
  std::vector<std::string> r;
  for (auto& [id, spec] : specs_) r.push_back(id);
  return r;
}

bool Catalog::contains(const std::string& id) {
  if (!valid_id(id)) return false;
  std::lock_guard lk(mu_);
  if (!specs_.count(id)) rescan_locked();
  return specs_.count(id) > 0;
}

std::shared_ptr<BrickSource> Catalog::source(const std::string& id) {
  std::unique_lock lk(mu_);
  if (!valid_id(id) || (!specs_.count(id) && (rescan_locked(), !specs_.count(id))))
    throw UsageError("dataset '" + id + "' is not in the catalog");
  auto it = open_.find(id);
  if (it != open_.end()) return it->second;
  std::string spec = specs_[id];
  lk.unlock();
  // Opening reads a store's index: not under the lock, so other datasets are not held up.
  auto src = open_source(spec, cache_bytes_);
  lk.lock();
  auto [pos, inserted] = open_.emplace(id, src);
  return pos->second;
}

nlohmann::json describe_source(const SourceInfo& info, const std::string& kind) {
  nlohmann::json j;
  j["id"] = info.id;
  j["kind"] = kind;
  j["dims"] = {info.dims[0], info.dims[1], info.dims[2]};
  j["dtype"] = dtype_name(info.dtype);
  j["spacing"] = {info.spacing[0], info.spacing[1], info.spacing[2]};
  j["value_range"] = {info.value_range[0], info.value_range[1]};
  j["levels"] = nlohmann::json::array();
  for (auto& l : info.levels) j["levels"].push_back({{"dims", {l.dims[0], l.dims[1], l.dims[2]}}});
  j["compression"] = info.compression;
  j["disk_brick"] = info.disk_brick;
  j["ghost"] = info.ghost;
  j["file_bytes"] = info.file_bytes;
  if (!info.metadata.is_null() && !info.metadata.empty()) j["metadata"] = info.metadata;
  return j;
}

nlohmann::json Catalog::describe(const std::string& id) {
  auto src = source(id);
  nlohmann::json j = describe_source(src->info(), procedural_.count(id) ? "procedural" : "store");
  j["id"] = id;
  return j;
}

nlohmann::json Catalog::histogram(const std::string& id, int bins) {
  {
    std::lock_guard lk(mu_);
    auto it = histograms_.find(id);
    if (it != histograms_.end()) return it->second;
  }
  auto src = source(id);
  const SourceInfo& info = src->info();
  int level = int(info.levels.size()) - 1;
  for (int l = 0; l < int(info.levels.size()); ++l) {
    const auto& d = info.levels[l].dims;
    if (d[0] * d[1] * d[2] <= (int64_t(1) << 21)) {
      level = l;
      break;
    }
  }
  Dims3 dims = info.levels.empty() ? info.dims : info.levels[level].dims;
  size_t n = size_t(dims[0] * dims[1] * dims[2]);
  std::vector<uint8_t> buf(n * dtype_size(info.dtype));
  src->read_box(level, {0, 0, 0}, dims, buf.data());
  double lo = info.value_range[0], hi = info.value_range[1];
  std::vector<uint64_t> counts(bins, 0);
  double scale = hi > lo ? bins / (hi - lo) : 0;
  for (size_t i = 0; i < n; ++i) {
    double v = load_voxel(buf.data(), info.dtype, i);
    if (!std::isfinite(v)) continue;
    int b = int((v - lo) * scale);
    counts[std::clamp(b, 0, bins - 1)]++;
  }
  nlohmann::json j = {{"dataset", id}, {"range", {lo, hi}}, {"bins", bins}, {"counts", counts},
                      {"level", level}, {"voxels", n}};
  std::lock_guard lk(mu_);
  histograms_[id] = j;
  return j;
}

CacheStats Catalog::cache_totals() {
  std::vector<std::shared_ptr<BrickSource>> srcs;
  {
    std::lock_guard lk(mu_);
    for (auto& [id, s] : open_) srcs.push_back(s);
  }
  CacheStats t;
  for (auto& s : srcs) {
    CacheStats c = s->cache_stats();
    t.hits += c.hits;
    t.misses += c.misses;
    t.evictions += c.evictions;
    t.bytes += c.bytes;
    t.capacity += c.capacity;
    t.entries += c.entries;
  }
  return t;
}

}  // namespace gridleap::net
