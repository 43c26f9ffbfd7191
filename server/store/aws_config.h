#pragma once
// Where an S3 client's region, endpoint and credentials come from, resolved as the AWS CLI and
// SDKs do: the environment first, then the shared credentials and config files' profile.
#include <functional>
#include <string>

namespace gridleap {

struct AwsConfig {
  std::string access_key, secret_key, session_token;  // empty access_key: unsigned requests
  std::string region = "us-east-1";
  std::string endpoint;  // AWS_ENDPOINT_URL(_S3) or the profile's endpoint_url; empty: AWS itself
  std::string profile = "default";
};

using EnvLookup = std::function<const char*(const char*)>;

// AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_SESSION_TOKEN, AWS_REGION, AWS_DEFAULT_REGION,
// AWS_PROFILE, AWS_ENDPOINT_URL_S3, AWS_ENDPOINT_URL, AWS_SHARED_CREDENTIALS_FILE,
// AWS_CONFIG_FILE, HOME. Error naming the file when AWS_PROFILE names a profile that neither
// file has, or a profile has a key id without a secret.
AwsConfig resolve_aws_config(const EnvLookup& env);
AwsConfig resolve_aws_config();

}  // namespace gridleap
