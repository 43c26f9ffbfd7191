#pragma once
// The remote transports behind open_object_store (object_store_http.cpp).
#include <memory>
#include <string>

#include "store/object_store.h"

namespace gridleap {

// "http(s)://host[:port]/prefix": GET with Range requests over libcurl.
std::unique_ptr<ObjectStore> open_http_store(const std::string& url);
// "s3://bucket/prefix": the S3 API with SigV4 (AWS_* environment, ~/.aws, AWS_ENDPOINT_URL).
std::unique_ptr<ObjectStore> open_s3_store(const std::string& url);

}  // namespace gridleap
