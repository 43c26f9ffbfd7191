#pragma once
// AWS Signature Version 4 for request headers (the S3 transport signs every attempt).
#include <string>
#include <utility>
#include <vector>

namespace gridleap::sigv4 {

using Headers = std::vector<std::pair<std::string, std::string>>;

std::string sha256_hex(const std::string& data);
extern const char kEmptySha256[];  // sha256_hex("")
// RFC 3986 percent-encoding of all but the unreserved characters; '/' kept when keep_slash.
std::string uri_encode(const std::string& s, bool keep_slash);
// Sorted, encoded "k=v&k=v" from decoded parameters.
std::string canonical_query(std::vector<std::pair<std::string, std::string>> params);

struct Signed {
  std::string canonical_request, string_to_sign, signature, authorization;
};

// Signs every header given (names any case). amz_date is "YYYYMMDDTHHMMSSZ"; canonical_uri is
// already encoded (S3 encodes each path segment once).
Signed sign(const std::string& method, const std::string& canonical_uri, const std::string& canonical_query,
            const Headers& headers, const std::string& payload_hash, const std::string& amz_date,
            const std::string& region, const std::string& service, const std::string& access_key,
            const std::string& secret_key);

// The current time as an amz_date.
std::string amz_date_now();

}  // namespace gridleap::sigv4
