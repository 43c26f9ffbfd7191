// gridleap serve: the render server (HTTP + WebSocket on one port).
#include "cli/command.h"

#include <cstdio>
#include <cstdlib>
#include <memory>

#include "core/error.h"
#include "net/server.h"

namespace {

struct ServeArgs {
  std::string data, catalog, listen = "127.0.0.1:8080", token, engine = "vulkan", web_root, jobs_dir;
  int max_sessions = 16, brick = 32, threads = 0, device = -1;
  uint64_t pool_mb = 256, cache_mb = 1024;
  double max_rate = 200;
  std::vector<std::string> procedural;
};

gridleap::cli::Register reg("serve", 60, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto a = std::make_shared<ServeArgs>();
  auto* sub = app.add_subcommand("serve", "Serve datasets to browsers and scripts over HTTP and WebSocket");
  sub->add_option("--data", a->data,
                  "folder of stores and OME-Zarr images (told by content); each is a dataset named by its file "
                  "name less .glstore, .ome.zarr or .zarr");
  sub->add_option("--catalog", a->catalog,
                  "FILE.json naming datasets by id: SOURCE (path or URL), channel, time step, default TF "
                  "(docs/server.md); clients see the ids only");
  sub->add_option("--listen", a->listen, "ADDRESS:PORT (loopback by default; others need --token)")
      ->capture_default_str();
  sub->add_option("--token", a->token, "required of every API call and stream (Bearer header or hello); "
                                       "default from GRIDLEAP_TOKEN");
  sub->add_option("--max-sessions", a->max_sessions, "stream sessions at once (HTTP 503 beyond)")
      ->capture_default_str();
  sub->add_option("--pool-mb", a->pool_mb, "GPU brick pool of the device, shared by every session, MiB")->capture_default_str();
  sub->add_option("--cache-mb", a->cache_mb, "host brick cache of each dataset, MiB")->capture_default_str();
  sub->add_option("--engine", a->engine, "vulkan or reference")
      ->check(CLI::IsMember({"vulkan", "reference"}))
      ->capture_default_str();
  sub->add_option("--brick", a->brick, "render brick edge: 16, 32, 64")
      ->check(CLI::IsMember({16, 32, 64}))
      ->capture_default_str();
  sub->add_option("--threads", a->threads, "decode / reference threads (0: all cores)")->capture_default_str();
  sub->add_option("--device", a->device, "Vulkan device index (-1: best)")->capture_default_str();
  sub->add_option("--procedural", a->procedural,
                  "procedural datasets (default mandelbulb?size=512 and marschner-lobb?size=64); "
                  "'none' for none");
  sub->add_option("--web-root", a->web_root,
                  "folder of the web client (default: GRIDLEAP_WEB_ROOT, else the source tree's client/web)");
  sub->add_option("--jobs-dir", a->jobs_dir,
                  "folder for movie jobs' frames (POST /api/v1/jobs; default: a temporary folder, removed at exit)");
  sub->add_option("--max-msg-rate", a->max_rate, "client messages per second per session")->capture_default_str();
  run = [a] {
    using namespace gridleap;
    net::ServerConfig cfg;
    net::parse_listen(a->listen, &cfg.host, &cfg.port);
    cfg.data_dir = a->data;
    cfg.catalog_file = a->catalog;
    cfg.token = a->token;
    if (cfg.token.empty())
      if (const char* t = std::getenv("GRIDLEAP_TOKEN")) cfg.token = t;
    cfg.max_sessions = a->max_sessions;
    cfg.cache_mb = a->cache_mb;
    cfg.renderer.engine = a->engine == "reference" ? Engine::Reference : Engine::Vulkan;
    cfg.renderer.pool_mb = a->pool_mb;
    cfg.renderer.brick = a->brick;
    cfg.renderer.threads = a->threads;
    cfg.renderer.device = a->device;
    if (a->procedural.size() == 1 && a->procedural[0] == "none")
      cfg.procedural.clear();
    else if (!a->procedural.empty())
      cfg.procedural = a->procedural;
    cfg.web_root = a->web_root;
    cfg.jobs_dir = a->jobs_dir;
    // A deploy/bundle.sh launcher sets it: the binary has moved away from its source tree.
    if (cfg.web_root.empty())
      if (const char* w = std::getenv("GRIDLEAP_WEB_ROOT")) cfg.web_root = w;
    if (!(a->max_rate > 0)) throw UsageError("--max-msg-rate: must be positive");
    cfg.max_messages_per_second = a->max_rate;
    net::Server server(cfg);
    server.run_until_signal([&] {
      std::printf("gridleap serve: listening on %s (open it in a browser)\n", server.url().c_str());
      std::fflush(stdout);
    });
    return 0;
  };
  return sub;
});

}  // namespace
