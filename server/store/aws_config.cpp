#include "store/aws_config.h"

#include <cstdlib>
#include <fstream>
#include <map>

#include "core/error.h"

namespace gridleap {
namespace {

using Ini = std::map<std::string, std::map<std::string, std::string>>;

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

// The AWS shared-file dialect of INI. Indented lines continue a nested block (e.g. "s3 =" then
// settings for that service), which these readers do not need: they are skipped.
Ini read_ini(const std::string& path) {
  Ini ini;
  std::ifstream in(path);
  std::string line, section;
  while (std::getline(in, line)) {
    if (!line.empty() && (line[0] == ' ' || line[0] == '\t')) continue;
    line = trim(line);
    if (line.empty() || line[0] == '#' || line[0] == ';') continue;
    if (line[0] == '[' && line.back() == ']') {
      section = trim(line.substr(1, line.size() - 2));
      ini[section];
      continue;
    }
    auto eq = line.find('=');
    if (eq == std::string::npos || section.empty()) continue;
    ini[section][trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
  }
  return ini;
}

const std::map<std::string, std::string>* find(const Ini& ini, const std::string& name) {
  auto it = ini.find(name);
  return it == ini.end() ? nullptr : &it->second;
}

std::string value(const std::map<std::string, std::string>* s, const char* key) {
  if (!s) return "";
  auto it = s->find(key);
  return it == s->end() ? "" : it->second;
}

}  // namespace

AwsConfig resolve_aws_config(const EnvLookup& env) {
  auto get = [&](const char* n) -> std::string {
    const char* v = env(n);
    return v ? v : "";
  };
  AwsConfig c;
  std::string home = get("HOME");
  std::string cred_file = get("AWS_SHARED_CREDENTIALS_FILE");
  if (cred_file.empty() && !home.empty()) cred_file = home + "/.aws/credentials";
  std::string conf_file = get("AWS_CONFIG_FILE");
  if (conf_file.empty() && !home.empty()) conf_file = home + "/.aws/config";
  bool named = !get("AWS_PROFILE").empty();
  if (named) c.profile = get("AWS_PROFILE");

  Ini creds = cred_file.empty() ? Ini{} : read_ini(cred_file);
  Ini conf = conf_file.empty() ? Ini{} : read_ini(conf_file);
  // The credentials file names sections by profile; the config file says "profile NAME" except
  // for the default profile.
  auto* cs = find(creds, c.profile);
  auto* fs = find(conf, c.profile == "default" ? "default" : "profile " + c.profile);
  if (named && !cs && !fs)
    throw Error("AWS_PROFILE=" + c.profile + ": no such profile in " + cred_file + " or " + conf_file);

  c.access_key = get("AWS_ACCESS_KEY_ID");
  c.secret_key = get("AWS_SECRET_ACCESS_KEY");
  c.session_token = get("AWS_SESSION_TOKEN");
  std::string from = "the environment";
  if (c.access_key.empty()) {
    for (auto [s, file] : {std::pair{cs, cred_file}, std::pair{fs, conf_file}}) {
      if (!value(s, "aws_access_key_id").empty()) {
        c.access_key = value(s, "aws_access_key_id");
        c.secret_key = value(s, "aws_secret_access_key");
        c.session_token = value(s, "aws_session_token");
        from = file + " [" + c.profile + "]";
        break;
      }
    }
  }
  if (!c.access_key.empty() && c.secret_key.empty())
    throw Error(from + ": an access key id without a secret access key");

  for (std::string r : {get("AWS_REGION"), get("AWS_DEFAULT_REGION"), value(fs, "region")})
    if (!r.empty()) {
      c.region = r;
      break;
    }
  for (std::string e : {get("AWS_ENDPOINT_URL_S3"), get("AWS_ENDPOINT_URL"), value(fs, "endpoint_url")})
    if (!e.empty()) {
      while (!e.empty() && e.back() == '/') e.pop_back();
      c.endpoint = e;
      break;
    }
  return c;
}

AwsConfig resolve_aws_config() {
  return resolve_aws_config([](const char* n) { return static_cast<const char*>(std::getenv(n)); });
}

}  // namespace gridleap
