#include "store/s3_sigv4.h"

#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <cctype>
#include <ctime>

#include "core/error.h"

namespace gridleap::sigv4 {
namespace {

std::string hex(const unsigned char* p, size_t n) {
  static const char d[] = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (size_t i = 0; i < n; ++i) {
    s[2 * i] = d[p[i] >> 4];
    s[2 * i + 1] = d[p[i] & 15];
  }
  return s;
}

std::string hmac(const std::string& key, const std::string& data) {
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  GL_CHECK(HMAC(EVP_sha256(), key.data(), int(key.size()), reinterpret_cast<const unsigned char*>(data.data()),
                data.size(), out, &n));
  return std::string(reinterpret_cast<char*>(out), n);
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Leading and trailing spaces dropped, inner runs of spaces made one, as the canonical form asks.
std::string trim_all(const std::string& v) {
  std::string out;
  bool space = false;
  for (char c : v) {
    if (c == ' ' || c == '\t') {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += c;
  }
  return out;
}

}  // namespace

const char kEmptySha256[] = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";

std::string sha256_hex(const std::string& data) {
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  GL_CHECK(EVP_Digest(data.data(), data.size(), out, &n, EVP_sha256(), nullptr));
  return hex(out, n);
}

std::string uri_encode(const std::string& s, bool keep_slash) {
  static const char d[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~' || (keep_slash && c == '/')) {
      out += char(c);
    } else {
      out += '%';
      out += d[c >> 4];
      out += d[c & 15];
    }
  }
  return out;
}

std::string canonical_query(std::vector<std::pair<std::string, std::string>> params) {
  for (auto& [k, v] : params) {
    k = uri_encode(k, false);
    v = uri_encode(v, false);
  }
  std::sort(params.begin(), params.end());
  std::string q;
  for (auto& [k, v] : params) q += (q.empty() ? "" : "&") + k + "=" + v;
  return q;
}

Signed sign(const std::string& method, const std::string& canonical_uri, const std::string& query,
            const Headers& headers, const std::string& payload_hash, const std::string& amz_date,
            const std::string& region, const std::string& service, const std::string& access_key,
            const std::string& secret_key) {
  GL_CHECK(amz_date.size() == 16);
  Headers h;
  for (auto& [k, v] : headers) h.emplace_back(lower(k), trim_all(v));
  std::sort(h.begin(), h.end());
  std::string canon_headers, signed_headers;
  for (auto& [k, v] : h) {
    canon_headers += k + ":" + v + "\n";
    signed_headers += (signed_headers.empty() ? "" : ";") + k;
  }
  Signed s;
  s.canonical_request = method + "\n" + canonical_uri + "\n" + query + "\n" + canon_headers + "\n" +
                        signed_headers + "\n" + payload_hash;
  std::string day = amz_date.substr(0, 8);
  std::string scope = day + "/" + region + "/" + service + "/aws4_request";
  s.string_to_sign = "AWS4-HMAC-SHA256\n" + amz_date + "\n" + scope + "\n" + sha256_hex(s.canonical_request);
  std::string k = hmac(hmac(hmac(hmac("AWS4" + secret_key, day), region), service), "aws4_request");
  std::string sig = hmac(k, s.string_to_sign);
  s.signature = hex(reinterpret_cast<const unsigned char*>(sig.data()), sig.size());
  s.authorization = "AWS4-HMAC-SHA256 Credential=" + access_key + "/" + scope + ", SignedHeaders=" + signed_headers +
                    ", Signature=" + s.signature;
  return s;
}

std::string amz_date_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

}  // namespace gridleap::sigv4
