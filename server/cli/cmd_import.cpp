// gridleap import INPUT -o STORE: build a bricked multiresolution store from a volume.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/command.h"
#include "core/error.h"
#include "core/progress.h"
#include "store/import_temp.h"
#include "store/importer.h"

namespace {
using namespace gridleap;

struct ImportArgs {
  std::string input, out, dtype, compress = "lz4";
  std::vector<int64_t> dims;
  std::vector<double> spacing;
  int64_t brick = 64, ghost = 1;
  int threads = 0;
  bool big_endian = false, quiet = false;
};

// The temporary store an interrupted import removes (set before the import starts; the
// handler only reads it).
char g_temp_path[4096];

extern "C" void on_interrupt(int sig) {
  if (g_temp_path[0]) ::unlink(g_temp_path);
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

int run_import(const ImportArgs& a) {
  RawOptions raw;
  if (!a.dims.empty()) {
    if (a.dims.size() != 3) throw UsageError("--dims: expected X,Y,Z");
    for (auto d : a.dims)
      if (d < 1) throw UsageError("--dims: every dimension must be at least 1");
    raw.dims = Dims3{a.dims[0], a.dims[1], a.dims[2]};
  }
  if (!a.dtype.empty()) raw.dtype = parse_dtype(a.dtype, "--dtype");
  if (!a.spacing.empty()) {
    if (a.spacing.size() != 3) throw UsageError("--spacing: expected SX,SY,SZ");
    for (auto s : a.spacing)
      if (!(s > 0)) throw UsageError("--spacing: every spacing must be positive");
    raw.spacing = {a.spacing[0], a.spacing[1], a.spacing[2]};
  }
  raw.big_endian = a.big_endian;
  ImportOptions o;
  o.brick = a.brick;
  o.ghost = a.ghost;
  o.compression = a.compress;
  o.threads = a.threads;
  o.progress = !a.quiet;
  std::string tmp = import_temp_path(a.out);
  if (tmp.size() < sizeof g_temp_path) std::memcpy(g_temp_path, tmp.c_str(), tmp.size() + 1);
  struct sigaction sa {};
  sa.sa_handler = on_interrupt;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaction(s, &sa, nullptr);
  ImportResult r = import_volume(a.input, raw, o, a.out);
  g_temp_path[0] = 0;
  nlohmann::json j{{"output", a.out},
                   {"input_bytes", r.input_bytes},
                   {"output_bytes", r.output_bytes},
                   {"bricks", r.bricks},
                   {"seconds", r.seconds},
                   {"mb_per_s", r.seconds > 0 ? r.input_bytes / 1e6 / r.seconds : 0.0}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

gridleap::cli::Register reg("import", 10, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto* sub = app.add_subcommand("import", "Build a bricked multiresolution store from a volume");
  auto a = std::make_shared<ImportArgs>();
  sub->add_option("input", a->input,
                  "raw file, .nrrd/.nhdr, .nii/.nii.gz, .tif/.tiff, a folder of TIFFs, an OME-Zarr (PATH?c=N&t=N) or procedural:NAME?size=N")
      ->required();
  sub->add_option("-o,--output", a->out, "the store to write (NAME.glstore)")->required();
  sub->add_option("--brick", a->brick, "disk brick edge: a power of two in 16..256")->capture_default_str();
  sub->add_option("--ghost", a->ghost, "ghost voxels on each side of a brick")->capture_default_str();
  sub->add_option("--compress", a->compress, "lz4, zstd or none")->capture_default_str();
  sub->add_option("--threads", a->threads, "encode threads (0: all cores)")->capture_default_str();
  sub->add_option("--dims", a->dims, "raw input: X,Y,Z")->delimiter(',');
  sub->add_option("--dtype", a->dtype, "raw input: uint8, uint16, int16 or float32");
  sub->add_option("--spacing", a->spacing, "raw input: SX,SY,SZ")->delimiter(',');
  sub->add_flag("--big-endian", a->big_endian, "raw input is big-endian");
  sub->add_flag("-q,--quiet", a->quiet, "no progress bar");
  run = [a] { return run_import(*a); };
  return sub;
});

}  // namespace
