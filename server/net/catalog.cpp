#include "net/catalog.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>

#include "core/error.h"
#include "net/protocol.h"
#include "store/object_store.h"
#include "store/store_format.h"
#include "store/zarr_source.h"

namespace fs = std::filesystem;

namespace gridleap::net {

namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// Replaces every occurrence of what in s by with.
void replace_all(std::string& s, const std::string& what, const std::string& with) {
  if (what.empty()) return;
  for (size_t pos = s.find(what); pos != std::string::npos; pos = s.find(what, pos + with.size()))
    s.replace(pos, what.size(), with);
}

}  // namespace

std::string data_entry_kind(const std::string& path) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) {
    char magic[sizeof store::kMagic] = {};
    std::ifstream f(path, std::ios::binary);
    f.read(magic, sizeof magic);
    bool store = f.gcount() == std::streamsize(sizeof magic) && std::memcmp(magic, store::kMagic, sizeof magic) == 0;
    return store ? "store" : "";
  }
  if (fs::is_directory(path, ec) && is_ome_zarr(path)) return "ome-zarr";
  return "";
}

bool Catalog::valid_id(const std::string& id) {
  if (id.empty() || id.size() > 128) return false;
  if (!std::isalnum(static_cast<unsigned char>(id[0]))) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  });
}

Catalog::Entry Catalog::plain_entry(const std::string& spec, const std::string& kind) {
  Entry e;
  e.spec = e.location = spec;
  e.kind = kind;
  return e;
}

Catalog::Catalog(std::string data_dir, std::vector<std::string> procedural, uint64_t cache_bytes,
                 const std::string& catalog_file)
    : data_dir_(std::move(data_dir)), cache_bytes_(cache_bytes) {
  for (auto& spec : procedural) {
    const std::string pre = "procedural:";
    if (spec.rfind(pre, 0) != 0) throw UsageError("--procedural: '" + spec + "' is not procedural:NAME?...");
    std::string id = spec.substr(pre.size(), spec.find('?') - pre.size());
    if (!valid_id(id)) throw UsageError("--procedural: bad name in '" + spec + "'");
    fixed_[id] = plain_entry(spec, "procedural");
  }
  if (!data_dir_.empty() && !fs::is_directory(data_dir_))
    throw UsageError("--data: '" + data_dir_ + "' is not a folder");
  if (!catalog_file.empty()) load_file(catalog_file, Schemas());
  std::lock_guard lk(mu_);
  rescan_locked();
}

Catalog::~Catalog() = default;

void Catalog::load_file(const std::string& path, const Schemas& schemas) {
  std::ifstream f(path);
  if (!f) throw UsageError("--catalog: cannot read '" + path + "'");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("--catalog: " + path + ": not valid JSON (" + e.what() + ")");
  }
  schemas.validate("catalog", j, "--catalog: " + path);
  const fs::path base = fs::path(path).parent_path();
  for (auto& [id, d] : j["datasets"].items()) {
    const std::string where = "--catalog: " + path + ": datasets." + id;
    if (fixed_.count(id)) throw UsageError(where + ": the id is taken by a --procedural dataset");
    Entry e;
    e.location = d["source"].get<std::string>();
    // A plain path is relative to the catalog file; URLs and procedural specs are as they are.
    if (e.location.rfind("procedural:", 0) != 0 && e.location.find("://") == std::string::npos &&
        fs::path(e.location).is_relative())
      e.location = (base / e.location).string();
    e.spec = e.location;
    e.kind = e.location.rfind("procedural:", 0) == 0 ? "procedural" : "";
    if (d.contains("channel") || d.contains("time")) {
      e.selection = true;
      e.spec += "?c=" + std::to_string(d.value("channel", 0)) + "&t=" + std::to_string(d.value("time", 0));
    }
    if (d.contains("tf")) {
      try {
        e.tf = tf_from_json(d["tf"], where + ".tf");
      } catch (const Error& err) {
        throw UsageError(err.what());
      }
      e.tf_json = d["tf"];
    }
    if (d.contains("title")) e.title = d["title"];
    fixed_[id] = std::move(e);
  }
}

void Catalog::rescan_locked() {
  std::map<std::string, Entry> entries = fixed_;
  if (!data_dir_.empty()) {
    std::error_code ec;
    for (auto& de : fs::directory_iterator(data_dir_, ec)) {
      std::string name = de.path().filename().string();
      // Hidden files and the partial outputs of an import or export under way are not datasets.
      if (name.empty() || name[0] == '.' || ends_with(name, ".partial")) continue;
      std::string kind = data_entry_kind(de.path().string());
      if (kind.empty()) continue;
      std::string id = name;
      for (const char* ext : {".glstore", ".ome.zarr", ".zarr"})
        if (ends_with(id, ext)) {
          id.resize(id.size() - std::strlen(ext));
          break;
        }
      if (!valid_id(id) || entries.count(id)) continue;  // procedural and catalog-file names win
      entries[id] = plain_entry(de.path().string(), kind);
    }
  }
  // A source that went away (or whose entry changed) closes once its sessions let go of it.
  for (auto it = open_.begin(); it != open_.end();)
    if (!entries.count(it->first) || entries[it->first].spec != it->second->info().spec) {
      histograms_.erase(it->first);
      it = open_.erase(it);
    } else {
      ++it;
    }
  entries_ = std::move(entries);
}

std::vector<std::string> Catalog::ids() {
  std::lock_guard lk(mu_);
  rescan_locked();
  std::vector<std::string> r;
  for (auto& [id, e] : entries_) r.push_back(id);
  return r;
}

bool Catalog::contains(const std::string& id) {
  if (!valid_id(id)) return false;
  std::lock_guard lk(mu_);
  if (!entries_.count(id)) rescan_locked();
  return entries_.count(id) > 0;
}

std::shared_ptr<BrickSource> Catalog::source(const std::string& id) {
  std::unique_lock lk(mu_);
  if (!valid_id(id) || (!entries_.count(id) && (rescan_locked(), !entries_.count(id))))
    throw UsageError("dataset '" + id + "' is not in the catalog");
  auto it = open_.find(id);
  if (it != open_.end()) return it->second;
  Entry e = entries_[id];
  lk.unlock();
  // Opening reads a store's index: not under the lock, so other datasets are not held up.
  std::shared_ptr<BrickSource> src;
  try {
    if (e.selection && !is_ome_zarr(e.location))
      throw Error(e.location + ": channel and time select within an OME-Zarr image, and this is none");
    src = open_source(e.spec, cache_bytes_);
  } catch (const UsageError& err) {
    throw UsageError(public_message(id, err.what()));
  } catch (const std::exception& err) {
    throw Error(public_message(id, err.what()));
  }
  lk.lock();
  auto [pos, inserted] = open_.emplace(id, src);
  return pos->second;
}

std::optional<TransferFunction> Catalog::default_tf(const std::string& id) {
  std::lock_guard lk(mu_);
  auto it = entries_.find(id);
  return it == entries_.end() ? std::nullopt : it->second.tf;
}

std::string Catalog::public_message(const std::string& id, const std::string& msg) {
  std::optional<Entry> e;
  {
    std::lock_guard lk(mu_);
    auto it = entries_.find(id);
    if (it != entries_.end()) e = it->second;
  }
  if (!e || e->kind == "procedural") return msg;
  std::fprintf(stderr, "gridleap serve: dataset '%s': %s\n", id.c_str(), msg.c_str());
  // The location as written, and as the transport names it in messages (no credentials).
  std::vector<std::string> forms = {e->spec, e->location};
  try {
    std::string shown = open_object_store(e->location)->url("");
    if (!shown.empty() && shown.back() == '/') shown.pop_back();
    forms.push_back(shown);
  } catch (const std::exception&) {
  }
  std::string out = msg;
  const std::string named = "dataset '" + id + "'";
  for (auto& f : forms) {
    replace_all(out, f + "/", named + ", object ");
    replace_all(out, f, named);
  }
  // The transport's details name hosts and ports ("(Failed to connect to HOST port 443 ...)",
  // "(Could not resolve host: BUCKET.s3...)"): the log has them, clients do not.
  static const std::regex detail(R"( \([^()]*(port |host|://|[0-9]+\.[0-9]+\.[0-9]+\.[0-9]+)[^()]*\))");
  return std::regex_replace(out, detail, "");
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
  const SourceInfo& info = src->info();
  Entry e;
  {
    std::lock_guard lk(mu_);
    if (entries_.count(id)) e = entries_[id];
  }
  std::string kind = e.kind == "procedural" ? "procedural" : info.metadata.contains("ome_zarr") ? "ome-zarr" : "store";
  nlohmann::json j = describe_source(info, kind);
  j["id"] = id;
  if (!e.title.is_null()) j["title"] = e.title;
  if (!e.tf_json.is_null()) j["tf"] = e.tf_json;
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
  try {
    src->read_box(level, {0, 0, 0}, dims, buf.data());
  } catch (const std::exception& e) {
    throw Error(public_message(id, e.what()));
  }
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
    t.fetch_requests += c.fetch_requests;
    t.fetch_bytes += c.fetch_bytes;
    t.fetch_retries += c.fetch_retries;
    t.fetch_ms += c.fetch_ms;

  }
  return t;
}

}  // namespace gridleap::net
