#include "core/error.h"
#include "store/object_store_remote.h"

// Placeholder until the libcurl transport lands (issue 12): remote URLs are refused clearly.
namespace gridleap {

std::unique_ptr<ObjectStore> open_http_store(const std::string& url) {
  throw UsageError(url + ": HTTP sources are not built into this gridleap");
}

std::unique_ptr<ObjectStore> open_s3_store(const std::string& url) {
  throw UsageError(url + ": S3 sources are not built into this gridleap");
}

}  // namespace gridleap
