#pragma once
// The datasets a server offers: stores (*.glstore) under its data folder, named by file name
// without extension, and procedural sources named by their kind. Clients only ever name ids
// from here; no request reaches the file system with a path of its own. Thread-safe.
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "store/brick_source.h"

namespace gridleap::net {

class Catalog {
 public:
  // procedural: specs such as "procedural:mandelbulb?size=256" (id "mandelbulb").
  Catalog(std::string data_dir, std::vector<std::string> procedural, uint64_t cache_bytes);

  // Rescans the data folder (new stores appear, removed ones go), then lists ids.
  std::vector<std::string> ids();
  bool contains(const std::string& id);
  // Opens on first use and keeps it: every session on a dataset shares one BrickSource and so
  // its host cache. Throws UsageError for an unknown id, Error when the store fails to open.
  std::shared_ptr<BrickSource> source(const std::string& id);
  nlohmann::json describe(const std::string& id);
  // counts over `bins` equal bins of the value range, from the finest level of at most
  // 2^21 voxels. Cached per id.
  nlohmann::json histogram(const std::string& id, int bins = 256);
  // Summed over the open sources.
  CacheStats cache_totals();

  static bool valid_id(const std::string& id);

 private:
  void rescan_locked();
  std::string data_dir_;
  uint64_t cache_bytes_;
  std::mutex mu_;
  std::map<std::string, std::string> specs_;  // id -> spec
  std::map<std::string, std::shared_ptr<BrickSource>> open_;
  std::map<std::string, nlohmann::json> histograms_;
  std::map<std::string, std::string> procedural_;  // id -> spec
};

nlohmann::json describe_source(const SourceInfo& info, const std::string& kind);

}  // namespace gridleap::net
