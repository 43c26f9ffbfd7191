// gridleap batch JOB.json -o OUTDIR [--resume] [--shard K/N]
#include <cstdio>
#include <memory>

#include "batch/job.h"
#include "batch/runner.h"
#include "cli/command.h"
#include "core/progress.h"

namespace {

struct BatchArgs {
  std::string job, out, shard = "0/1";
  bool resume = false, quiet = false;
};

gridleap::cli::Register reg("batch", 40, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto a = std::make_shared<BatchArgs>();
  auto* sub = app.add_subcommand("batch", "Render a job's frame sequence into a folder (resumable, shardable)");
  sub->add_option("job", a->job, "job file (JSON, see proto/batch-job.schema.json)")->required();
  sub->add_option("-o,--out", a->out, "output folder: frames and manifest.json")->required();
  sub->add_flag("--resume", a->resume, "skip frames the manifest lists whose files are intact");
  sub->add_option("--shard", a->shard, "render frames i with i mod N == K (K/N)");
  sub->add_flag("-q,--quiet", a->quiet, "no progress bar and no JSON lines");
  run = [a] {
    using namespace gridleap;
    batch::Job job = batch::load_job(a->job);
    batch::RunOptions o;
    o.out_dir = a->out;
    o.resume = a->resume;
    o.shard = batch::parse_shard(a->shard);
    bool tty = Progress::stderr_is_terminal();
    o.progress_bar = !a->quiet;
    // A terminal gets the bar; a log or a pipe gets one JSON object per line.
    if (!tty && !a->quiet)
      o.on_event = [](const nlohmann::json& e) {
        std::fputs((e.dump() + "\n").c_str(), stdout);
        std::fflush(stdout);
      };
    batch::RunResult r = batch::run_batch(job, o);
    if (r.not_converged)
      std::fprintf(stderr, "gridleap batch: %d frame(s) stopped at max_passes before converging (see manifest.json)\n",
                   r.not_converged);
    if (tty && !a->quiet)
      std::fprintf(stderr, "gridleap batch: %d rendered, %d skipped, %.1f s\n", r.rendered, r.skipped, r.seconds);
    return 0;
  };
  return sub;
});

}  // namespace
