#include "store/http_client.h"

#include <curl/curl.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "core/error.h"

namespace gridleap {
namespace {

int env_int(const char* name, int def, int lo, int hi) {
  const char* v = std::getenv(name);
  if (!v || !*v) return def;
  char* end = nullptr;
  long x = std::strtol(v, &end, 10);
  if (*end || x < lo || x > hi)
    throw UsageError(std::string(name) + "=" + v + ": expected an integer in " + std::to_string(lo) + ".." +
                     std::to_string(hi));
  return int(x);
}

void global_init() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

size_t on_body(char* p, size_t size, size_t n, void* user) {
  auto* out = static_cast<std::vector<uint8_t>*>(user);
  out->insert(out->end(), reinterpret_cast<uint8_t*>(p), reinterpret_cast<uint8_t*>(p) + size * n);
  return size * n;
}

size_t on_header(char* p, size_t size, size_t n, void* user) {
  auto* resp = static_cast<HttpResponse*>(user);
  std::string line(p, size * n);
  if (line.rfind("HTTP/", 0) == 0) resp->content_range.clear();  // a new response (after a redirect)
  static const char kName[] = "content-range:";
  if (line.size() > sizeof kName - 1 &&
      strncasecmp(line.c_str(), kName, sizeof kName - 1) == 0) {
    std::string v = line.substr(sizeof kName - 1);
    auto b = v.find_first_not_of(" \t"), e = v.find_last_not_of(" \t\r\n");
    resp->content_range = b == std::string::npos ? "" : v.substr(b, e - b + 1);
  }
  return size * n;
}

// Failures a later attempt may not see: the network, the server's load, a stall.
bool transient(CURLcode c) {
  switch (c) {
    case CURLE_COULDNT_CONNECT:
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_OPERATION_TIMEDOUT:
    case CURLE_RECV_ERROR:
    case CURLE_SEND_ERROR:
    case CURLE_GOT_NOTHING:
    case CURLE_PARTIAL_FILE:
    case CURLE_SSL_CONNECT_ERROR:
    case CURLE_HTTP2:
    case CURLE_HTTP2_STREAM:
      return true;
    default:
      return false;
  }
}

bool retry_status(long s) { return s >= 500 || s == 429 || s == 408; }

}  // namespace

std::string http_status_text(long s) {
  const char* why = "";
  switch (s) {
    case 400: why = " Bad Request"; break;
    case 401: why = " Unauthorized"; break;
    case 403: why = " Forbidden"; break;
    case 404: why = " Not Found"; break;
    case 416: why = " Range Not Satisfiable"; break;
    case 429: why = " Too Many Requests"; break;
    case 500: why = " Internal Server Error"; break;
    case 502: why = " Bad Gateway"; break;
    case 503: why = " Service Unavailable"; break;
    case 504: why = " Gateway Timeout"; break;
  }
  return "HTTP " + std::to_string(s) + why;
}

HttpOptions HttpOptions::from_env() {
  HttpOptions o;
  o.parallel = env_int("GRIDLEAP_HTTP_PARALLEL", o.parallel, 1, 256);
  o.attempts = env_int("GRIDLEAP_HTTP_ATTEMPTS", o.attempts, 1, 20);
  o.backoff_ms = env_int("GRIDLEAP_HTTP_BACKOFF_MS", o.backoff_ms, 0, 60000);
  o.connect_timeout_ms = env_int("GRIDLEAP_HTTP_CONNECT_TIMEOUT_MS", o.connect_timeout_ms, 1, 600000);
  o.stall_timeout_s = env_int("GRIDLEAP_HTTP_STALL_TIMEOUT_S", o.stall_timeout_s, 1, 3600);
  return o;
}

HttpClient::HttpClient(HttpOptions opt) : opt_(opt) {
  global_init();
  CURLSH* sh = curl_share_init();
  GL_CHECK(sh);
  curl_share_setopt(sh, CURLSHOPT_USERDATA, share_mu_);
  curl_share_setopt(sh, CURLSHOPT_LOCKFUNC, +[](CURL*, curl_lock_data d, curl_lock_access, void* u) {
    static_cast<std::mutex*>(u)[int(d) % 16].lock();
  });
  curl_share_setopt(sh, CURLSHOPT_UNLOCKFUNC, +[](CURL*, curl_lock_data d, void* u) {
    static_cast<std::mutex*>(u)[int(d) % 16].unlock();
  });
  curl_share_setopt(sh, CURLSHOPT_SHARE, CURL_LOCK_DATA_DNS);
  curl_share_setopt(sh, CURLSHOPT_SHARE, CURL_LOCK_DATA_CONNECT);
  curl_share_setopt(sh, CURLSHOPT_SHARE, CURL_LOCK_DATA_SSL_SESSION);
  share_ = sh;
}

HttpClient::~HttpClient() {
  for (void* h : idle_) curl_easy_cleanup(static_cast<CURL*>(h));
  curl_share_cleanup(static_cast<CURLSH*>(share_));
}

void* HttpClient::acquire() {
  std::unique_lock lk(mu_);
  cv_.wait(lk, [&] { return !idle_.empty() || live_ < opt_.parallel; });
  if (!idle_.empty()) {
    void* h = idle_.back();
    idle_.pop_back();
    return h;
  }
  ++live_;
  lk.unlock();
  CURL* h = curl_easy_init();
  GL_CHECK(h);
  return h;
}

void HttpClient::release(void* h) {
  {
    std::lock_guard lk(mu_);
    idle_.push_back(h);
  }
  cv_.notify_one();
}

HttpResponse HttpClient::perform(const HttpRequest& req) {
  struct Handle {
    HttpClient* c;
    void* h;
    ~Handle() { c->release(h); }
  } held{this, acquire()};
  CURL* h = static_cast<CURL*>(held.h);
  std::string last_error;
  int tried = 0;
  for (int attempt = 0; attempt < opt_.attempts; ++attempt) {
    ++tried;
    if (attempt > 0) {
      ++retries_;
      int ms = opt_.backoff_ms << std::min(attempt - 1, 10);
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(ms, 10000)));
    }
    HttpResponse resp;
    if (req.range) resp.body.reserve(size_t(req.range->length));
    curl_easy_reset(h);
    curl_easy_setopt(h, CURLOPT_SHARE, static_cast<CURLSH*>(share_));
    curl_easy_setopt(h, CURLOPT_URL, req.url.c_str());
    curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(h, CURLOPT_CONNECTTIMEOUT_MS, long(opt_.connect_timeout_ms));
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_LIMIT, 1L);
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_TIME, long(opt_.stall_timeout_s));
    curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, on_body);
    curl_easy_setopt(h, CURLOPT_WRITEDATA, &resp.body);
    curl_easy_setopt(h, CURLOPT_HEADERFUNCTION, on_header);
    curl_easy_setopt(h, CURLOPT_HEADERDATA, &resp);
    curl_easy_setopt(h, CURLOPT_ACCEPT_ENCODING, "identity");
    if (req.method == "HEAD") curl_easy_setopt(h, CURLOPT_NOBODY, 1L);
    if (req.follow_redirects) {
      curl_easy_setopt(h, CURLOPT_FOLLOWLOCATION, 1L);
      curl_easy_setopt(h, CURLOPT_MAXREDIRS, 5L);
    }
    std::string range;
    if (req.range) {
      GL_CHECK(req.range->length > 0);
      range = std::to_string(req.range->offset) + "-" + std::to_string(req.range->offset + req.range->length - 1);
      curl_easy_setopt(h, CURLOPT_RANGE, range.c_str());
    } else if (req.suffix) {
      GL_CHECK(*req.suffix > 0);
      range = "-" + std::to_string(*req.suffix);
      curl_easy_setopt(h, CURLOPT_RANGE, range.c_str());
    }
    curl_slist* hdrs = nullptr;
    if (req.headers)
      for (const std::string& line : req.headers()) hdrs = curl_slist_append(hdrs, line.c_str());
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, hdrs);
    char errbuf[CURL_ERROR_SIZE] = "";
    curl_easy_setopt(h, CURLOPT_ERRORBUFFER, errbuf);

    auto t0 = std::chrono::steady_clock::now();
    CURLcode rc = curl_easy_perform(h);
    // The handle goes back to the pool: it must not keep pointers into this attempt's locals.
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, nullptr);
    curl_easy_setopt(h, CURLOPT_ERRORBUFFER, nullptr);
    curl_slist_free_all(hdrs);
    ++requests_;
    latency_us_ += uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(
                                std::chrono::steady_clock::now() - t0)
                                .count());
    bytes_ += resp.body.size();
    if (rc != CURLE_OK) {
      // curl's own message names the host at most; the URL we show is added by the caller.
      last_error = std::string(curl_easy_strerror(rc)) + (*errbuf ? std::string(" (") + errbuf + ")" : "");
      if (!transient(rc)) break;
      continue;
    }
    curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, &resp.status);
    if (retry_status(resp.status)) {
      last_error = http_status_text(resp.status);
      continue;
    }
    return resp;
  }
  ++errors_;
  throw Error(req.shown + ": " + last_error + " after " + std::to_string(tried) +
              (tried == 1 ? " attempt" : " attempts"));
}

TransportStats HttpClient::stats() const {
  TransportStats s;
  s.requests = requests_.load();
  s.bytes = bytes_.load();
  s.retries = retries_.load();
  s.errors = errors_.load();
  s.latency_ms = double(latency_us_.load()) / 1e3;
  return s;
}

}  // namespace gridleap
