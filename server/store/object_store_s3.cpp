#include "core/error.h"
#include "store/aws_config.h"
#include "store/object_store_remote.h"
#include "store/s3_sigv4.h"

namespace gridleap {
namespace {

std::string xml_element(const std::vector<uint8_t>& body, const std::string& name) {
  std::string s(body.begin(), body.end());
  auto b = s.find("<" + name + ">");
  if (b == std::string::npos) return "";
  b += name.size() + 2;
  auto e = s.find("</" + name + ">", b);
  return e == std::string::npos ? "" : s.substr(b, e - b);
}

// "s3://bucket/prefix": keys below prefix. Path-style requests (endpoint/bucket/key) when an
// endpoint is configured (MinIO, Ceph, moto) or the bucket name has dots (TLS names);
// virtual-hosted (bucket.s3.region.amazonaws.com/key) otherwise, as AWS asks.
class S3ObjectStore final : public RemoteObjectStore {
 public:
  explicit S3ObjectStore(const std::string& url) : cfg_(resolve_aws_config()) {
    std::string rest = url.substr(5);
    auto slash = rest.find('/');
    bucket_ = rest.substr(0, slash);
    prefix_ = slash == std::string::npos ? "" : rest.substr(slash + 1);
    while (!prefix_.empty() && prefix_.back() == '/') prefix_.pop_back();
    if (bucket_.empty() || bucket_.find_first_of("?# ") != std::string::npos)
      throw UsageError(url + ": expected s3://BUCKET[/PREFIX]");
    std::string origin;
    if (!cfg_.endpoint.empty()) {
      origin = cfg_.endpoint;
      path_base_ = "/" + bucket_;
    } else if (bucket_.find('.') != std::string::npos) {
      origin = "https://s3." + cfg_.region + ".amazonaws.com";
      path_base_ = "/" + bucket_;
    } else {
      origin = "https://" + bucket_ + ".s3." + cfg_.region + ".amazonaws.com";
    }
    auto scheme = origin.find("://");
    if (scheme == std::string::npos)
      throw UsageError("AWS endpoint " + origin + ": expected http(s)://HOST[:PORT]");
    auto path_at = origin.find('/', scheme + 3);
    host_ = origin.substr(scheme + 3, path_at == std::string::npos ? std::string::npos : path_at - scheme - 3);
    if (path_at != std::string::npos) path_base_ = origin.substr(path_at) + path_base_;
    origin_ = origin.substr(0, path_at);
  }

  std::string url(const std::string& key) const override { return "s3://" + bucket_ + "/" + object(key); }

 protected:
  HttpRequest request(const std::string& key) const override {
    HttpRequest r;
    std::string path = path_base_ + "/" + sigv4::uri_encode(object(key), true);
    r.url = origin_ + path;
    r.shown = url(key);
    r.headers = [this, path] {
      std::vector<std::string> lines{"Host: " + host_};
      if (cfg_.access_key.empty()) return lines;  // anonymous: a public bucket
      std::string date = sigv4::amz_date_now();
      sigv4::Headers h{{"host", host_}, {"x-amz-content-sha256", sigv4::kEmptySha256}, {"x-amz-date", date}};
      if (!cfg_.session_token.empty()) h.emplace_back("x-amz-security-token", cfg_.session_token);
      auto s = sigv4::sign("GET", path, "", h, sigv4::kEmptySha256, date, cfg_.region, "s3", cfg_.access_key,
                           cfg_.secret_key);
      for (size_t i = 1; i < h.size(); ++i) lines.push_back(h[i].first + ": " + h[i].second);
      lines.push_back("Authorization: " + s.authorization);
      return lines;
    };
    return r;
  }

  // S3 errors carry <Code> and <Message>; neither repeats a secret.
  std::string explain(const HttpResponse& r) const override {
    std::string code = xml_element(r.body, "Code"), msg = xml_element(r.body, "Message");
    if (code.empty()) return "";
    return msg.empty() ? code : code + ": " + msg;
  }

 private:
  std::string object(const std::string& key) const {
    if (prefix_.empty()) return key;
    return key.empty() ? prefix_ : prefix_ + "/" + key;
  }

  AwsConfig cfg_;
  std::string bucket_, prefix_, origin_, host_, path_base_;
};

}  // namespace

std::unique_ptr<ObjectStore> open_s3_store(const std::string& url) { return std::make_unique<S3ObjectStore>(url); }

}  // namespace gridleap
