#pragma once
// Where a source's bytes live: a folder on a file system, an http(s):// prefix, or an
// s3://bucket/prefix. Stores (.glstore read by ranges) and OME-Zarr readers (metadata and chunk
// objects by key) read through this one interface, so every reader works on every transport.
// Every method is thread-safe. Keys are '/'-separated paths relative to the root ("" is the
// root object itself, e.g. a .glstore file named by the URL).
#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace gridleap {

struct TransportStats {
  uint64_t requests = 0, bytes = 0, retries = 0, errors = 0;
  double latency_ms = 0;  // summed over requests
};

class ObjectStore {
 public:
  virtual ~ObjectStore() = default;
  // The whole object, or nullopt when it does not exist (file missing, HTTP 404, S3 NoSuchKey).
  // Throws Error naming url(key) on any other failure (403, 5xx after retries, I/O).
  virtual std::optional<std::vector<uint8_t>> get(const std::string& key) = 0;
  // Bytes [offset, offset + length) of an object; Error naming url(key) when it is shorter.
  virtual std::vector<uint8_t> get_range(const std::string& key, uint64_t offset, uint64_t length) = 0;
  // Several ranges of one object, in the order asked. Remote stores coalesce ranges at most
  // max_gap bytes apart into one request (the gap's bytes are fetched and dropped) and fetch the
  // rest in parallel; the default reads them one by one.
  static constexpr uint64_t kCoalesceGap = 64 << 10;
  struct Range {
    uint64_t offset = 0, length = 0;
  };
  virtual std::vector<std::vector<uint8_t>> get_ranges(const std::string& key, const std::vector<Range>& ranges,
                                                       uint64_t max_gap = kCoalesceGap) {
    std::vector<std::vector<uint8_t>> out;
    out.reserve(ranges.size());
    for (const Range& r : ranges) out.push_back(get_range(key, r.offset, r.length));
    return out;
  }
  // Size in bytes; Error when the object does not exist.
  virtual uint64_t size(const std::string& key) = 0;
  // The last min(n, size) bytes of an object and its size; throws as size() does. Remote stores
  // ask for both in one request (a suffix Range), where size() and get_range() would take two
  // round trips: a sharded Zarr array reads each shard's index so.
  struct Tail {
    std::vector<uint8_t> bytes;
    uint64_t size = 0;
  };
  virtual Tail get_tail(const std::string& key, uint64_t n) {
    uint64_t s = size(key), k = std::min(n, s);
    return {get_range(key, s - k, k), s};
  }
  // Where key is, for messages: never contains a credential.
  virtual std::string url(const std::string& key) const = 0;
  virtual TransportStats stats() const { return {}; }
};

// A local path (file or folder), "file://…", "http(s)://…" or "s3://bucket/prefix".
// Throws UsageError for a malformed URL or an unknown scheme.
std::unique_ptr<ObjectStore> open_object_store(const std::string& url);

// True when spec names a remote location (http, https, s3) rather than a local path.
bool is_remote_url(const std::string& spec);

}  // namespace gridleap
