#pragma once
// Errors: programmer errors abort through GL_CHECK; run-time failures throw gridleap::Error,
// whose message is the one line a user sees (it names the file, field or message and the
// problem) and whose exit_code is what the CLI returns (1 run-time, 2 usage).
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace gridleap {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& msg, int exit_code = 1)
      : std::runtime_error(msg), exit_code_(exit_code) {}
  int exit_code() const { return exit_code_; }

 private:
  int exit_code_;
};

// A bad command line or request: exit status 2, HTTP 400.
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& msg) : Error(msg, 2) {}
};

[[noreturn]] inline void check_failed(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "gridleap: internal check failed: %s at %s:%d\n", expr, file, line);
  std::abort();
}

}  // namespace gridleap

#define GL_CHECK(cond) \
  ((cond) ? (void)0 : ::gridleap::check_failed(#cond, __FILE__, __LINE__))
