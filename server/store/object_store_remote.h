#pragma once
// The remote transports behind open_object_store: plain HTTP(S) (object_store_http.cpp) and S3
// (object_store_s3.cpp), both reading through one HttpClient.
#include <memory>
#include <string>

#include "store/http_client.h"
#include "store/object_store.h"

namespace gridleap {

// "http(s)://host[:port]/prefix": GET with Range requests over libcurl.
std::unique_ptr<ObjectStore> open_http_store(const std::string& url);
// "s3://bucket/prefix": the S3 API with SigV4 (AWS_* environment, ~/.aws, AWS_ENDPOINT_URL).
std::unique_ptr<ObjectStore> open_s3_store(const std::string& url);

// What the HTTP and S3 stores share: the meaning of statuses, Range reads, coalescing.
class RemoteObjectStore : public ObjectStore {
 public:
  std::optional<std::vector<uint8_t>> get(const std::string& key) override;
  std::vector<uint8_t> get_range(const std::string& key, uint64_t offset, uint64_t length) override;
  std::vector<std::vector<uint8_t>> get_ranges(const std::string& key, const std::vector<Range>& ranges,
                                               uint64_t max_gap = kCoalesceGap) override;
  uint64_t size(const std::string& key) override;
  Tail get_tail(const std::string& key, uint64_t n) override;
  TransportStats stats() const override { return http_.stats(); }

  // Coalesced requests stop growing at this many bytes.
  static constexpr uint64_t kCoalesceMax = 16 << 20;

 protected:
  RemoteObjectStore() = default;
  // The GET (or HEAD) of key, without its range.
  virtual HttpRequest request(const std::string& key) const = 0;
  // The server's explanation of an error response, if it gives one ("" otherwise).
  virtual std::string explain(const HttpResponse&) const { return ""; }
  [[noreturn]] void fail(const std::string& key, const HttpResponse& r) const;
  // The object's size from a ranged response's Content-Range ("bytes a-b/size").
  uint64_t content_size(const std::string& key, const HttpResponse& r) const;

  HttpClient http_;
};

}  // namespace gridleap
