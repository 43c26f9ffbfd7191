#pragma once
// Each subcommand lives in its own file and registers itself here; main() builds the CLI11 app.
//
//   static gridleap::cli::Register reg("info", 20, [](CLI::App& app, gridleap::cli::Runner& run) {
//     auto* sub = app.add_subcommand("info", "...");
//     ... add options bound to shared_ptr'd state ...
//     run = [=] { ...; return 0; };
//     return sub;
//   });
//
// `gridleap bench <name>` subcommands use bench_group(app) as their parent.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace gridleap::cli {

using Runner = std::function<int()>;
// Creates the (leaf) subcommand, sets `run`, returns the subcommand.
using Setup = std::function<CLI::App*(CLI::App& app, Runner& run)>;

struct Command {
  std::string name;
  int order;  // position in `gridleap help`
  Setup setup;
};

std::vector<Command>& registry();

struct Register {
  Register(std::string name, int order, Setup setup) {
    registry().push_back({std::move(name), order, std::move(setup)});
  }
};

// The `bench` group, created on first use.
inline CLI::App* bench_group(CLI::App& app) {
  for (auto* b : app.get_subcommands({}))
    if (b->get_name() == "bench") return b;
  auto* b = app.add_subcommand("bench", "Benchmarks that print JSON");
  b->require_subcommand(1);
  return b;
}

}  // namespace gridleap::cli
