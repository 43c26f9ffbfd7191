#pragma once
// The datasets a server offers: what its data folder holds (stores and OME-Zarr images,
// recognised by content, not by name), the entries of a catalog file (id -> SOURCE: a path or
// URL, channel and time step, default TF; proto/schemas/catalog.schema.json), and procedural
// sources named by their kind. Clients only ever name ids from here: no request reaches a file
// system or URL of its own, and what the catalog tells clients (descriptions, errors) names
// ids, never a path, URL or credential. Thread-safe.
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/tf.h"
#include "store/brick_source.h"

namespace gridleap::net {

class Schemas;

class Catalog {
 public:
  // procedural: specs such as "procedural:mandelbulb?size=256" (id "mandelbulb").
  // catalog_file: a JSON catalog, validated against catalog.schema.json; empty for none.
  // Throws UsageError naming --data, --procedural or the catalog file and the field.
  Catalog(std::string data_dir, std::vector<std::string> procedural, uint64_t cache_bytes,
          const std::string& catalog_file = "");
  ~Catalog();

  // Rescans the data folder (new stores appear, removed ones go), then lists ids.
  std::vector<std::string> ids();
  bool contains(const std::string& id);
  // Opens on first use and keeps it: every session on a dataset shares one BrickSource and so
  // its host cache. Throws UsageError for an unknown id, Error when the source fails to open
  // (its message already redacted, see public_message).
  std::shared_ptr<BrickSource> source(const std::string& id);
  nlohmann::json describe(const std::string& id);
  // The catalog file's default TF of a dataset, if it names one.
  std::optional<TransferFunction> default_tf(const std::string& id);
  // counts over `bins` equal bins of the value range, from the finest level of at most
  // 2^21 voxels. Cached per id.
  nlohmann::json histogram(const std::string& id, int bins = 256);
  // Summed over the open sources.
  CacheStats cache_totals();
  // msg (an error about dataset id) with every mention of where the dataset lies replaced by
  // the id: "s3://lab/brain.ome.zarr/0/c/1/2/3: truncated" -> "dataset 'brain', object
  // 0/c/1/2/3: truncated"; the transport's details that name hosts are dropped. The full
  // message goes to the server's log.
  std::string public_message(const std::string& id, const std::string& msg);

  static bool valid_id(const std::string& id);

 private:
  struct Entry {
    std::string spec;      // what open_source takes
    std::string location;  // spec without its "?c=&t=" selection
    std::string kind;      // "store", "ome-zarr", "procedural"
    bool selection = false;
    std::optional<TransferFunction> tf;
    nlohmann::json tf_json, title;
  };
  static Entry plain_entry(const std::string& spec, const std::string& kind);
  void load_file(const std::string& path, const Schemas& schemas);
  void rescan_locked();
  std::string data_dir_;
  uint64_t cache_bytes_;
  std::mutex mu_;
  std::map<std::string, Entry> entries_;  // id -> entry
  std::map<std::string, std::shared_ptr<BrickSource>> open_;
  std::map<std::string, nlohmann::json> histograms_;
  std::map<std::string, Entry> fixed_;  // procedural and catalog-file entries: no rescan
};

nlohmann::json describe_source(const SourceInfo& info, const std::string& kind);

// What the data folder's entry at path is: "store" (a file that begins with the .glstore
// magic, whatever its name), "ome-zarr" (a folder holding an OME-Zarr group), or "" (neither).
std::string data_entry_kind(const std::string& path);

}  // namespace gridleap::net
