#pragma once
// Where the tests find the gridleap binary and the source tree's files (proto/, client/web): the
// paths of the build that compiled them, unless GRIDLEAP_BIN / GRIDLEAP_SOURCE_DIR say otherwise,
// as the launchers of a deploy/bundle.sh folder do on a host without the build tree.
#include <cstdlib>
#include <string>

namespace gridleap::test {

inline const char* env_or(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

// The gridleap executable.
inline const char* gridleap_bin() { return env_or("GRIDLEAP_BIN", GRIDLEAP_BIN); }
// The root of the files the tests read: proto/, client/web.
inline std::string source_dir() { return env_or("GRIDLEAP_SOURCE_DIR", GRIDLEAP_SOURCE_DIR); }

}  // namespace gridleap::test
