#include <algorithm>
#include <exception>
#include <thread>

#include "core/error.h"
#include "store/object_store_remote.h"
#include "store/s3_sigv4.h"

namespace gridleap {

void RemoteObjectStore::fail(const std::string& key, const HttpResponse& r) const {
  std::string why = explain(r);
  throw Error(url(key) + ": " + http_status_text(r.status) + (why.empty() ? "" : ": " + why));
}

std::optional<std::vector<uint8_t>> RemoteObjectStore::get(const std::string& key) {
  HttpResponse r = http_.perform(request(key));
  if (r.status == 404) return std::nullopt;
  if (r.status / 100 != 2) fail(key, r);
  return std::move(r.body);
}

std::vector<uint8_t> RemoteObjectStore::get_range(const std::string& key, uint64_t offset, uint64_t length) {
  if (length == 0) return {};
  HttpRequest req = request(key);
  req.range = Range{offset, length};
  HttpResponse r = http_.perform(req);
  if (r.status == 200) {
    // A server that ignores Range sends the whole object: take the part asked for.
    if (r.body.size() < offset + length)
      throw Error(url(key) + ": truncated (" + std::to_string(r.body.size()) + " bytes, asked for bytes " +
                  std::to_string(offset) + ".." + std::to_string(offset + length) + ")");
    return std::vector<uint8_t>(r.body.begin() + long(offset), r.body.begin() + long(offset + length));
  }
  if (r.status == 416)
    throw Error(url(key) + ": truncated (asked for bytes " + std::to_string(offset) + ".." +
                std::to_string(offset + length) + ", " + r.content_range + ")");
  if (r.status != 206) fail(key, r);
  if (r.body.size() != length)
    throw Error(url(key) + ": truncated (" + std::to_string(r.body.size()) + " of " + std::to_string(length) +
                " bytes at offset " + std::to_string(offset) + ")");
  return std::move(r.body);
}

std::vector<std::vector<uint8_t>> RemoteObjectStore::get_ranges(const std::string& key,
                                                               const std::vector<Range>& ranges,
                                                               uint64_t max_gap) {
  // Group neighbours (in offset order) into spans; each span is one request.
  std::vector<size_t> order(ranges.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ranges[a].offset < ranges[b].offset; });
  struct Span {
    uint64_t lo, hi;
    std::vector<size_t> members;
  };
  std::vector<Span> spans;
  for (size_t i : order) {
    const Range& r = ranges[i];
    if (r.length == 0) continue;
    uint64_t hi = r.offset + r.length;
    if (!spans.empty() && r.offset <= spans.back().hi + max_gap &&
        std::max(hi, spans.back().hi) - spans.back().lo <= kCoalesceMax) {
      spans.back().hi = std::max(spans.back().hi, hi);
      spans.back().members.push_back(i);
    } else {
      spans.push_back({r.offset, hi, {i}});
    }
  }
  std::vector<std::vector<uint8_t>> bytes(spans.size());
  std::vector<std::exception_ptr> errs(spans.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t s; (s = next++) < spans.size();) try {
        bytes[s] = get_range(key, spans[s].lo, spans[s].hi - spans[s].lo);
      } catch (...) {
        errs[s] = std::current_exception();
      }
  };
  size_t nthreads = std::min<size_t>(spans.size(), size_t(http_.parallel()));
  std::vector<std::thread> pool;
  for (size_t t = 1; t < nthreads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  for (auto& e : errs)
    if (e) std::rethrow_exception(e);
  std::vector<std::vector<uint8_t>> out(ranges.size());
  for (size_t s = 0; s < spans.size(); ++s)
    for (size_t i : spans[s].members) {
      auto b = bytes[s].begin() + long(ranges[i].offset - spans[s].lo);
      out[i].assign(b, b + long(ranges[i].length));
    }
  return out;
}

uint64_t RemoteObjectStore::size(const std::string& key) {
  // A one-byte Range GET, not HEAD: its Content-Range gives the size, and on failure the body
  // says why (HEAD responses have none, so an S3 signature error would read as a bare 403).
  HttpRequest req = request(key);
  req.range = Range{0, 1};
  HttpResponse r = http_.perform(req);
  if (r.status == 206 || r.status == 416) return content_size(key, r);
  if (r.status == 200) return r.body.size();
  if (r.status == 404) throw Error(url(key) + ": not found (" + http_status_text(r.status) + ")");
  fail(key, r);
}

uint64_t RemoteObjectStore::content_size(const std::string& key, const HttpResponse& r) const {
  auto slash = r.content_range.rfind('/');
  std::string total = slash == std::string::npos ? "*" : r.content_range.substr(slash + 1);
  if (total.empty() || total == "*" || total.find_first_not_of("0123456789") != std::string::npos)
    throw Error(url(key) + ": the server did not say the object's size (Content-Range: " + r.content_range + ")");
  return std::stoull(total);
}

ObjectStore::Tail RemoteObjectStore::get_tail(const std::string& key, uint64_t n) {
  if (n == 0) return {{}, size(key)};
  HttpRequest req = request(key);
  req.suffix = n;
  HttpResponse r = http_.perform(req);
  if (r.status == 206) {
    uint64_t total = content_size(key, r);
    if (r.body.size() != std::min(n, total))
      throw Error(url(key) + ": truncated (" + std::to_string(r.body.size()) + " of its last " +
                  std::to_string(std::min(n, total)) + " bytes)");
    return {std::move(r.body), total};
  }
  if (r.status == 200) {  // a server that ignores Range sends the whole object
    uint64_t total = r.body.size(), k = std::min(n, total);
    return {std::vector<uint8_t>(r.body.end() - long(k), r.body.end()), total};
  }
  if (r.status == 416) return {{}, content_size(key, r)};  // an empty object has no last bytes
  if (r.status == 404) throw Error(url(key) + ": not found (" + http_status_text(r.status) + ")");
  fail(key, r);
}

namespace {

// A URL split into what is sent and what messages show (no user:password@, no query string,
// which may carry a presigned token).
class HttpObjectStore final : public RemoteObjectStore {
 public:
  explicit HttpObjectStore(const std::string& url) {
    auto scheme = url.find("://");
    auto q = url.find('?');
    std::string base = url.substr(0, q);
    query_ = q == std::string::npos ? "" : url.substr(q);
    auto path_at = base.find('/', scheme + 3);
    std::string authority = base.substr(scheme + 3, path_at == std::string::npos ? std::string::npos : path_at - scheme - 3);
    if (authority.empty() || authority.find_first_of(" \t") != std::string::npos)
      throw UsageError(url.substr(0, scheme + 3) + "…: no host in the URL");
    while (base.size() > scheme + 3 && base.back() == '/') base.pop_back();
    base_ = base;
    auto at = authority.rfind('@');
    shown_ = base.substr(0, scheme + 3) + (at == std::string::npos ? authority : authority.substr(at + 1)) +
             (path_at == std::string::npos ? "" : base.substr(path_at));
  }

  std::string url(const std::string& key) const override { return key.empty() ? shown_ : shown_ + "/" + key; }

 protected:
  HttpRequest request(const std::string& key) const override {
    HttpRequest r;
    r.url = (key.empty() ? base_ : base_ + "/" + sigv4::uri_encode(key, true)) + query_;
    r.shown = url(key);
    r.follow_redirects = true;
    return r;
  }

 private:
  std::string base_, query_, shown_;
};

}  // namespace

std::unique_ptr<ObjectStore> open_http_store(const std::string& url) {
  return std::make_unique<HttpObjectStore>(url);
}

}  // namespace gridleap
