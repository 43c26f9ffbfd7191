#pragma once
// A thread-safe HTTP client over libcurl for the remote object stores: a bounded pool of easy
// handles sharing one connection cache (keep-alive across requests and threads), Range GETs,
// and retries with exponential backoff on 5xx, 429, timeouts and connection failures (never on
// other 4xx, which a retry cannot fix).
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "store/object_store.h"

namespace gridleap {

struct HttpRequest {
  std::string method = "GET";  // GET or HEAD
  std::string url;             // what is sent
  std::string shown;           // what messages name: never a credential
  std::optional<ObjectStore::Range> range;
  std::optional<uint64_t> suffix;  // instead of range: the last this many bytes (bytes=-n)
  bool follow_redirects = false;  // plain HTTP sources may redirect (e.g. to a presigned URL)
  // Extra header lines ("Name: value"), made anew for every attempt so that a signature can
  // carry the attempt's own time.
  std::function<std::vector<std::string>()> headers;
};

struct HttpResponse {
  long status = 0;
  std::vector<uint8_t> body;
  std::string content_range;  // the Content-Range header's value, if any
};

struct HttpOptions {
  int parallel = 8;              // requests in flight at once, over all threads
  int attempts = 4;              // tries per request, the first included
  int backoff_ms = 100;          // before the second try; doubles after each
  int connect_timeout_ms = 5000;
  int stall_timeout_s = 30;      // a transfer that moves no byte this long is a timeout
  // GRIDLEAP_HTTP_PARALLEL, GRIDLEAP_HTTP_ATTEMPTS, GRIDLEAP_HTTP_BACKOFF_MS,
  // GRIDLEAP_HTTP_CONNECT_TIMEOUT_MS and GRIDLEAP_HTTP_STALL_TIMEOUT_S override the defaults.
  static HttpOptions from_env();
};

class HttpClient {
 public:
  explicit HttpClient(HttpOptions opt = HttpOptions::from_env());
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  // The final response of any status that retrying cannot change; Error naming req.shown when
  // every attempt failed (transport error or 5xx).
  HttpResponse perform(const HttpRequest& req);
  TransportStats stats() const;
  int parallel() const { return opt_.parallel; }

 private:
  void* acquire();
  void release(void* h);

  HttpOptions opt_;
  void* share_ = nullptr;
  std::mutex share_mu_[16];  // one per curl_lock_data kind
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<void*> idle_;
  int live_ = 0;
  std::atomic<uint64_t> requests_{0}, bytes_{0}, retries_{0}, errors_{0}, latency_us_{0};
};

// "HTTP 403 Forbidden" style text for a status.
std::string http_status_text(long status);

}  // namespace gridleap
