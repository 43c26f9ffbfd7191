// How a spec is told to name an OME-Zarr image, and the image opened on what that test read.
#include <filesystem>
#include <mutex>

#include "core/error.h"
#include "store/zarr_source.h"

namespace gridleap {

namespace {

// A store whose get() answers remember: metadata that a probe read is not read again. The rest
// goes to the store underneath. Thread-safe (the levels' metadata are read in parallel).
class GetMemo final : public ObjectStore {
 public:
  GetMemo(ObjectStore& s, ZarrSource::Reads got) : s_(s), got_(std::move(got)) {}
  std::optional<std::vector<uint8_t>> get(const std::string& key) override {
    {
      std::lock_guard<std::mutex> lk(mu_);
      auto it = got_.find(key);
      if (it != got_.end()) return it->second;
    }
    auto v = s_.get(key);
    std::lock_guard<std::mutex> lk(mu_);
    got_[key] = v;
    return v;
  }
  std::vector<uint8_t> get_range(const std::string& key, uint64_t offset, uint64_t length) override {
    return s_.get_range(key, offset, length);
  }
  uint64_t size(const std::string& key) override { return s_.size(key); }
  std::string url(const std::string& key) const override { return s_.url(key); }
  ZarrSource::Reads take() {
    std::lock_guard<std::mutex> lk(mu_);
    return std::move(got_);
  }

 private:
  ObjectStore& s_;
  std::mutex mu_;
  ZarrSource::Reads got_;
};

// Where spec's image would be: empty when spec cannot name one (a .glstore, a missing path).
std::string zarr_location(const std::string& spec) {
  // A store's URL may carry a query of its own (a presigned URL), not a selection.
  const std::string path = spec.substr(0, spec.find('?'));
  if (path.size() > 8 && path.compare(path.size() - 8, 8, ".glstore") == 0) return "";
  std::string loc = ZarrSource::location_of(spec);
  if (!is_remote_url(loc) && !std::filesystem::is_directory(loc)) return "";
  return loc;
}

// The store of spec's image and what telling it an image read; no store where spec names none.
// A remote location that fails to answer (403, down) fails here with its reason; a local folder
// that cannot be read is no image (its reader then names the problem).
struct Probe {
  std::unique_ptr<ObjectStore> store;
  ZarrSource::Reads read;
};

Probe probe_ome_zarr(const std::string& spec) {
  std::string loc = zarr_location(spec);
  if (loc.empty()) return {};
  try {
    Probe p{open_object_store(loc), {}};
    GetMemo memo(*p.store, {});
    if (!zarr::looks_like_ome_zarr(memo)) return {};
    p.read = memo.take();
    return p;
  } catch (const Error&) {
    if (is_remote_url(loc)) throw;
    return {};
  }
}

}  // namespace

zarr::Multiscale ZarrSource::read_metadata(ObjectStore& store, Reads read) {
  GetMemo memo(store, std::move(read));
  return zarr::read_multiscale(memo);
}

std::shared_ptr<ZarrSource> open_ome_zarr(const std::string& spec, uint64_t cache_bytes) {
  Probe p = probe_ome_zarr(spec);
  if (!p.store) return nullptr;
  return std::make_shared<ZarrSource>(spec, cache_bytes, std::move(p.store), std::move(p.read));
}

bool is_ome_zarr(const std::string& spec) { return probe_ome_zarr(spec).store != nullptr; }

}  // namespace gridleap
