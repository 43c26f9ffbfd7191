#pragma once
// Real servers on loopback for the transport tests, each a child process started and stopped
// by the test: nginx serving a folder, moto as an S3 server, and a Python file server that
// answers 503 a set number of times. Each waits a bounded time for its port.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "store/store_test_util.h"

extern char** environ;

namespace gltest {

inline int free_port() {
  int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  GL_CHECK(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  socklen_t n = sizeof a;
  GL_CHECK(::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n) == 0);
  ::close(s);
  return ntohs(a.sin_port);
}

inline bool port_open(int port) {
  int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(uint16_t(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bool ok = ::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(s);
  return ok;
}

inline std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// A child process whose output goes to a log file; SIGTERM (then SIGKILL) when it goes away.
class Child {
 public:
  Child() = default;
  Child(const std::vector<std::string>& argv, const std::vector<std::string>& env_add, const std::string& log) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e) env.emplace_back(*e);
    env.insert(env.end(), env_add.begin(), env_add.end());
    std::vector<char*> av, ev;
    for (auto& s : argv) av.push_back(const_cast<char*>(s.c_str()));
    av.push_back(nullptr);
    for (auto& s : env) ev.push_back(const_cast<char*>(s.c_str()));
    ev.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    if (posix_spawnp(&pid_, av[0], &fa, nullptr, av.data(), ev.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  Child(Child&& o) noexcept : pid_(o.pid_) { o.pid_ = -1; }
  Child& operator=(Child&& o) noexcept {
    stop();
    pid_ = o.pid_;
    o.pid_ = -1;
    return *this;
  }
  ~Child() { stop(); }
  bool running() const { return pid_ > 0 && ::waitpid(pid_, nullptr, WNOHANG) == 0; }
  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    for (int i = 0; i < 100 && ::waitpid(pid_, nullptr, WNOHANG) == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (::waitpid(pid_, nullptr, WNOHANG) == 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

// Waits up to `seconds` for the child to listen on port; false if it died or never did.
inline bool wait_listening(const Child& c, int port, double seconds) {
  auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (port_open(port)) return true;
    if (!c.running()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  return false;
}

inline std::string find_program(const std::vector<std::string>& candidates) {
  for (auto& c : candidates)
    if (::access(c.c_str(), X_OK) == 0) return c;
  return "";
}

// The test venv's interpreter (deploy/install-python.sh), or "" without one.
inline std::string venv_python() {
  return find_program({std::string(GRIDLEAP_SOURCE_DIR) + "/build/venv-python/bin/python"});
}

inline std::string test_script(const std::string& name) {
  return std::string(GRIDLEAP_SOURCE_DIR) + "/tests/store/" + name;
}

// nginx serving `root` on a loopback port: one process (master_process off) in the foreground,
// its config, logs and temp folders in a private directory. `/forbidden/` answers 403,
// `/moved.glstore` redirects to `/vol.glstore`.
struct Nginx {
  TempDir dir;
  int port = 0;
  Child proc;
  std::string why_not;  // set when nginx is absent or did not start

  explicit Nginx(const std::string& root) {
    std::string exe = find_program({"/usr/sbin/nginx", "/usr/bin/nginx"});
    if (exe.empty()) {
      why_not = "nginx is not installed (deploy/install.sh installs nginx-light)";
      return;
    }
    port = free_port();
    std::string d = dir.path.string();
    std::ofstream(d + "/nginx.conf") << "daemon off;\nmaster_process off;\nworker_processes 1;\n"
                                     << "error_log " << d << "/error.log;\npid " << d << "/nginx.pid;\n"
                                     << "events { worker_connections 64; }\nhttp {\n  access_log " << d << "/access.log;\n"
                                     << "  client_body_temp_path " << d << "/body;\n  proxy_temp_path " << d
                                     << "/proxy;\n  fastcgi_temp_path " << d << "/fcgi;\n  uwsgi_temp_path " << d
                                     << "/uwsgi;\n  scgi_temp_path " << d << "/scgi;\n"
                                     << "  server {\n    listen 127.0.0.1:" << port << ";\n    root " << root
                                     << ";\n    location /forbidden/ { deny all; }\n"
                                     << "    location = /moved.glstore { return 302 /vol.glstore; }\n  }\n}\n";
    proc = Child({exe, "-p", d, "-c", d + "/nginx.conf", "-e", d + "/error.log"}, {}, d + "/stdout.log");
    if (!wait_listening(proc, port, 10)) why_not = "nginx did not start: " + slurp(d + "/error.log");
  }
  std::string url(const std::string& path) const { return "http://127.0.0.1:" + std::to_string(port) + "/" + path; }
  // How many requests so far asked for `path` (its access log's lines that name it).
  size_t requests_for(const std::string& path) const {
    std::ifstream in(dir.path.string() + "/access.log");
    size_t n = 0;
    for (std::string line; std::getline(in, line);) n += line.find(" /" + path + " HTTP/") != std::string::npos;
    return n;
  }
};

// tests/store/flaky_http_server.py: answers 503 to the first `fail` GETs.
struct FlakyServer {
  TempDir dir;
  int port = 0;
  Child proc;
  std::string why_not;

  FlakyServer(const std::string& root, int fail, int delay_ms = 0) {
    std::string py = find_program({"/usr/bin/python3"});
    if (py.empty()) {
      why_not = "python3 is not installed";
      return;
    }
    port = free_port();
    proc = Child({py, test_script("flaky_http_server.py"), "--root", root, "--port", std::to_string(port), "--fail",
                  std::to_string(fail), "--delay-ms", std::to_string(delay_ms)},
                 {}, dir.file("log"));
    if (!wait_listening(proc, port, 10)) why_not = "flaky_http_server.py did not start: " + slurp(dir.file("log"));
  }
  std::string url(const std::string& path) const { return "http://127.0.0.1:" + std::to_string(port) + "/" + path; }
};

// moto in server mode with signature checks on, a bucket and objects uploaded by
// tests/store/moto_setup.py with an IAM access key it creates.
struct Moto {
  TempDir dir;
  int port = 0;
  Child proc;
  std::string access_key, secret_key, why_not;

  // puts: "KEY=LOCAL_FILE" each.
  Moto(const std::string& bucket, const std::vector<std::string>& puts) {
    std::string py = venv_python();
    if (py.empty() || std::system((py + " -c 'import moto.server, boto3' 2>/dev/null").c_str()) != 0) {
      why_not = "moto[server] is not in build/venv-python (deploy/install-python.sh installs it)";
      return;
    }
    port = free_port();
    proc = Child({py, "-m", "moto.server", "-H", "127.0.0.1", "-p", std::to_string(port)},
                 {"INITIAL_NO_AUTH_ACTION_COUNT=3"}, dir.file("moto.log"));
    if (!wait_listening(proc, port, 30)) {
      why_not = "moto did not start: " + slurp(dir.file("moto.log"));
      return;
    }
    std::string cmd = py + " " + test_script("moto_setup.py") + " " + endpoint() + " " + bucket;
    for (auto& p : puts) cmd += " " + p;
    cmd += " >" + dir.file("keys") + " 2>" + dir.file("setup.log");
    if (std::system(cmd.c_str()) != 0) {
      why_not = "moto_setup.py failed: " + slurp(dir.file("setup.log"));
      return;
    }
    std::istringstream(slurp(dir.file("keys"))) >> access_key >> secret_key;
  }
  std::string endpoint() const { return "http://127.0.0.1:" + std::to_string(port); }
  // The environment a client needs, as "NAME=value" (shared files pointed away from ~/.aws).
  std::vector<std::string> env(const std::string& secret) const {
    return {"AWS_ACCESS_KEY_ID=" + access_key, "AWS_SECRET_ACCESS_KEY=" + secret,
            "AWS_ENDPOINT_URL=" + endpoint(), "AWS_REGION=us-east-1",
            "AWS_SHARED_CREDENTIALS_FILE=" + dir.file("none"), "AWS_CONFIG_FILE=" + dir.file("none")};
  }
};

}  // namespace gltest

namespace gltest {

// What f throws, or "(no error)".
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

struct CliResult {
  int rc = -1;
  std::string out, err;
};

// The gridleap executable with args (shell words) and extra "NAME=value" environment.
inline CliResult run_gridleap(const std::string& args, const TempDir& dir, const std::vector<std::string>& env = {}) {
  std::string cmd;
  for (auto& e : env) cmd += "'" + e + "' ";
  std::string o = dir.file(".out"), e = dir.file(".err");
  cmd = (env.empty() ? "" : "env " + cmd) + GRIDLEAP_BIN + " " + args + " >" + o + " 2>" + e;
  int st = std::system(cmd.c_str());
  CliResult r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  r.out = slurp(o);
  r.err = slurp(e);
  return r;
}

// A small multiresolution store (the Mandelbulb at 64^3 in 16^3 bricks) written by the importer.
inline std::string make_test_store(const TempDir& dir, const std::string& name) {
  std::string path = dir.file(name);
  auto r = run_gridleap("import 'procedural:mandelbulb?size=64' -o " + path + " --brick 16 --threads 2", dir);
  GL_CHECK(r.rc == 0);
  return path;
}

}  // namespace gltest
