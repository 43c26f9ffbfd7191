#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <map>

#include "cli/command.h"
#include "core/error.h"

namespace gridleap::cli {
std::vector<Command>& registry() {
  static std::vector<Command> r;  // filled during static initialisation, before main
  return r;
}
}  // namespace gridleap::cli

int main(int argc, char** argv) {
  using namespace gridleap;
  // Bricks, images and frames are large buffers allocated on many threads (loaders, encoder,
  // sessions): a fixed mmap threshold hands each back to the system when freed, instead of
  // glibc raising the threshold and keeping them in per-thread arenas, which grows the RSS with
  // the number of sessions.
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
  CLI::App app{"gridleap: ray-guided volume rendering of data larger than memory"};
  app.require_subcommand(1);
  app.set_version_flag("--version", GRIDLEAP_VERSION);
  auto& reg = cli::registry();
  std::sort(reg.begin(), reg.end(), [](auto& a, auto& b) { return a.order < b.order; });
  std::map<CLI::App*, cli::Runner> runners;
  for (auto& c : reg) {
    cli::Runner run;
    CLI::App* sub = c.setup(app, run);
    if (sub && run) runners[sub] = run;
  }
  CLI::App* help = app.add_subcommand("help", "Show the commands, or one command's options");
  std::string topic;
  help->add_option("command", topic, "a subcommand");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (help->parsed()) {
    if (topic.empty()) {
      std::fputs(app.get_formatter()->make_help(&app, "gridleap", CLI::AppFormatMode::Normal).c_str(), stdout);
      return 0;
    }
    try {
      std::fputs(app.get_subcommand(topic)->help().c_str(), stdout);
      return 0;
    } catch (const CLI::OptionNotFound&) {
      std::fprintf(stderr, "gridleap help: unknown command '%s'\n", topic.c_str());
      return 2;
    }
  }
  for (auto& [sub, run] : runners) {
    if (!sub->parsed()) continue;
    // "bench render" rather than "render": errors name the command as the user typed it.
    std::string name = sub->get_name();
    for (auto* p = sub->get_parent(); p && p != &app; p = p->get_parent())
      name = p->get_name() + " " + name;
    try {
      return run();
    } catch (const Error& e) {
      std::fprintf(stderr, "gridleap %s: %s\n", name.c_str(), e.what());
      return e.exit_code();
    } catch (const CLI::ParseError& e) {
      return app.exit(e) == 0 ? 0 : 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gridleap %s: %s\n", name.c_str(), e.what());
      return 1;
    }
  }
  return 2;
}
