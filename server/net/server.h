#pragma once
// `gridleap serve`: HTTP and WebSocket on one port (Boost.Beast, kept inside server/net).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "render/frame_renderer.h"

namespace gridleap::net {

struct ServerConfig {
  std::string data_dir;            // stores and OME-Zarr images; may be empty
  std::string catalog_file;        // a catalog file (proto/schemas/catalog.schema.json); may be empty
  std::string host = "127.0.0.1";  // a non-loopback address needs a token
  uint16_t port = 8080;            // 0: any free port (tests)
  std::string token;               // empty: none required (loopback only)
  int max_sessions = 16;
  uint64_t cache_mb = 1024;  // host brick cache per dataset
  RendererConfig renderer;   // engine, pool_mb, brick, threads ...
  std::vector<std::string> procedural = {"procedural:mandelbulb?size=512",
                                         "procedural:marschner-lobb?size=64"};
  std::string web_root;       // the web client; empty: the one in the source tree it was built from
  int io_threads = 2;
  double max_messages_per_second = 200;  // per session; bursts of twice that
  size_t max_http_renders = 16;          // queued or running POST /api/v1/render
  std::string jobs_dir;  // movie jobs' output (POST /api/v1/jobs); empty: a private temporary folder
};

// True for 127.0.0.0/8, ::1 and "localhost".
bool is_loopback_host(const std::string& host);
// "HOST:PORT", "[v6]:PORT" or "PORT". Throws UsageError naming --listen.
void parse_listen(const std::string& s, std::string* host, uint16_t* port);

class Server {
 public:
  // Checks the configuration (a token for non-loopback addresses, the data folder) and opens
  // the catalog. Throws UsageError / Error.
  explicit Server(ServerConfig cfg);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds and starts the network threads and the render thread. Throws Error if it cannot bind.
  void start();
  uint16_t port() const;
  std::string url() const;
  // Stops accepting, closes every stream (going away), answers pending renders, and joins
  // every thread; bounded by about 3 s whatever the clients do.
  void stop();
  // start(), on_started(), then block until SIGINT or SIGTERM, then stop().
  void run_until_signal(const std::function<void()>& on_started = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gridleap::net
