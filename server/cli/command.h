#pragma once
// Each subcommand lives in its own file and registers itself here; main() builds the CLI11 app.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace gridleap::cli {

struct Command {
  std::string name;
  int order;  // position in `gridleap help`
  // Adds the subcommand to app and returns the function that runs it (returns an exit status).
  std::function<std::function<int()>(CLI::App& app)> setup;
};

std::vector<Command>& registry();

struct Register {
  Register(std::string name, int order, std::function<std::function<int()>(CLI::App&)> setup) {
    registry().push_back({std::move(name), order, std::move(setup)});
  }
};

}  // namespace gridleap::cli
