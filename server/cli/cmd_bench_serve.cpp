// gridleap bench serve: stream sessions against an in-process server, JSON on stdout.
#include "cli/command.h"

#include <cstdio>
#include <memory>
#include <sstream>

#include "core/error.h"
#include "net/bench.h"

namespace {

gridleap::cli::Register reg("bench-serve", 210, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto o = std::make_shared<gridleap::net::ServeBenchOptions>();
  auto size = std::make_shared<std::string>("256x256");
  auto engine = std::make_shared<std::string>("vulkan");
  auto* sub = gridleap::cli::bench_group(app)->add_subcommand(
      "serve", "Frames per second and latency percentiles of stream sessions (1, 4, 8 at once)");
  sub->add_option("--dataset", o->dataset, "dataset id")->capture_default_str();
  sub->add_option("--sessions", o->sessions, "session counts to run")->capture_default_str();
  sub->add_option("--size", *size, "viewport WxH")->capture_default_str();
  sub->add_option("--updates", o->updates, "camera updates per session and phase")->capture_default_str();
  sub->add_option("--engine", *engine, "vulkan or reference")
      ->check(CLI::IsMember({"vulkan", "reference"}))
      ->capture_default_str();
  sub->add_option("--pool-mb", o->renderer.pool_mb, "GPU brick pool of the device, shared by every session, MiB")->capture_default_str();
  sub->add_option("--cache-mb", o->cache_mb, "host cache per dataset, MiB")->capture_default_str();
  sub->add_option("--threads", o->renderer.threads, "decode / reference threads")->capture_default_str();
  sub->add_option("--data", o->data_dir, "folder of stores");
  sub->add_option("--scenario", o->scenario,
                  "sessions: the session counts; interaction: one session, moving updates --interval-ms apart; "
                  "second-session: a second session opens what a first rendered; cold-neighbour: warm frames "
                  "of one session while another pages --cold-dataset")
      ->check(CLI::IsMember({"sessions", "interaction", "second-session", "cold-neighbour"}))
      ->capture_default_str();
  sub->add_option("--interval-ms", o->interval_ms, "interaction: time between camera updates")->capture_default_str();
  sub->add_option("--cold-dataset", o->cold_dataset, "cold-neighbour: the procedural source the other session pages")
      ->capture_default_str();
  sub->add_option("--procedural", o->procedural, "procedural datasets")->capture_default_str();
  run = [o, size, engine, sub] {
    using namespace gridleap;
    int w = 0, h = 0;
    char x = 0;
    std::istringstream in(*size);
    if (!(in >> w >> x >> h) || x != 'x' || w < 1 || h < 1 || w > 8192 || h > 8192)
      throw UsageError("--size: expected WxH within 8192x8192, got '" + *size + "'");
    o->width = w;
    o->height = h;
    o->renderer.engine = *engine == "reference" ? Engine::Reference : Engine::Vulkan;
    std::string cmd = "gridleap bench serve";
    for (auto* opt : sub->get_options())
      if (opt->count() && opt->get_name() != "--help") {
        cmd += " " + opt->get_name();
        for (auto& r : opt->results()) cmd += " " + r;
      }
    o->command = cmd;
    nlohmann::json out = o->scenario == "interaction"      ? net::bench_interaction(*o)
                         : o->scenario == "second-session" ? net::bench_second_session(*o)
                         : o->scenario == "cold-neighbour" ? net::bench_cold_neighbour(*o)
                                                           : net::bench_serve(*o);
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  };
  return sub;
});

}  // namespace
