#pragma once
// Shared by the CLI tests: running the built gridleap and reading what it wrote.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "test_paths.h"

extern char** environ;

namespace gltest {

struct Result {
  int rc = -1;
  std::string out;  // stdout and stderr together
};

inline Result run(const std::string& args) {
  std::string cmd = std::string(gridleap::test::gridleap_bin()) + " " + args + " 2>&1";
  Result r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  int st = ::pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// Starts the built binary with `args` (no shell in between), stdout and stderr to the files
// named; -1 if it cannot be started.
inline pid_t spawn_gridleap(std::vector<std::string> args, const std::string& out, const std::string& err) {
  args.insert(args.begin(), gridleap::test::gridleap_bin());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid;
  int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

// The exit status, or 128 + the signal that ended it.
inline int wait_status(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

struct Run {
  int status = -1;
  std::string err;
};

// Runs the built binary with `args` to its end; stdout and stderr pass through files in `dir`
// (removed after), stderr is returned.
inline Run run_gridleap(const std::string& dir, std::vector<std::string> args) {
  std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  Run r;
  pid_t pid = spawn_gridleap(std::move(args), out, err);
  if (pid < 0) return r;
  r.status = wait_status(pid);
  std::ifstream f(err);
  r.err.assign(std::istreambuf_iterator<char>(f), {});
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

inline std::vector<uint8_t> slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

}  // namespace gltest
