// gridleap export SOURCE -o OUT.ome.zarr: every level of a source as an OME-Zarr image.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/command.h"
#include "store/brick_source.h"
#include "store/zarr_writer.h"

namespace {
using namespace gridleap;

struct ExportArgs {
  std::string source, out;
  ZarrWriteOptions o;
};

gridleap::cli::Register reg("export", 15, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto* sub = app.add_subcommand("export", "Write a source, all its levels, as an OME-Zarr image");
  auto a = std::make_shared<ExportArgs>();
  sub->add_option("source", a->source, "STORE.glstore, an OME-Zarr or procedural:NAME?size=N")->required();
  sub->add_option("-o,--output", a->out, "the image to write (NAME.ome.zarr, must not exist)")->required();
  sub->add_option("--zarr-version", a->o.zarr_version, "2 (NGFF 0.4) or 3 (NGFF 0.5)")->capture_default_str();
  sub->add_option("--chunk", a->o.chunk, "chunk edge in voxels")->capture_default_str();
  sub->add_option("--shard", a->o.shard, "shard edge (Zarr v3; a multiple of --chunk; 0: none)")->capture_default_str();
  sub->add_option("--codec", a->o.codec, "blosc (lz4, shuffle), zstd or none")->capture_default_str();
  run = [a] {
    auto src = open_source(a->source, 256ull << 20);
    ZarrWriteResult r = write_ome_zarr(*src, a->out, a->o);
    nlohmann::json j{{"output", a->out},         {"zarr_version", a->o.zarr_version}, {"levels", src->info().levels.size()},
                     {"chunks", r.chunks},       {"empty_chunks", r.empty_chunks},   {"objects", r.objects},
                     {"bytes", r.bytes},         {"seconds", r.seconds}};
    std::printf("%s\n", j.dump().c_str());
    return 0;
  };
  return sub;
});

}  // namespace
