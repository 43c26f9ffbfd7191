// gridleap info STORE|procedural:...: the dataset's description as JSON.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/command.h"
#include "store/brick_source.h"
#include "store/level_step.h"
#include "store/store.h"
#include "store/zarr_source.h"

namespace {
using namespace gridleap;

nlohmann::json info_json(BrickSource& src) {
  const SourceInfo& i = src.info();
  nlohmann::json j;
  j["id"] = i.id;
  j["source"] = i.spec;
  j["dims"] = i.dims;
  j["dtype"] = dtype_name(i.dtype);
  j["spacing"] = i.spacing;
  // Procedural sources have no disk bricks; their level bricks are counted at 64.
  int64_t B = i.disk_brick > 0 ? i.disk_brick : 64;
  j["brick"] = i.disk_brick;
  j["ghost"] = i.ghost;
  j["compression"] = i.compression;
  j["value_range"] = i.value_range;
  auto* zs = dynamic_cast<ZarrSource*>(&src);
  nlohmann::json lv = nlohmann::json::array();
  for (size_t L = 0; L < i.levels.size(); ++L) {
    const LevelDesc& l = i.levels[L];
    nlohmann::json e{{"dims", l.dims}, {"bricks", brick_count(l.dims, B)}, {"step", level_step(i, int(L))}};
    // An OME-Zarr's own levels are read by chunk; the coarser ones are built in memory.
    if (zs && int(L) < zs->source_levels()) {
      const Dims3& c = zs->chunk_dims(int(L));
      e["chunks"] = c;
      e["bricks"] = (l.dims[0] + c[0] - 1) / c[0] * ((l.dims[1] + c[1] - 1) / c[1]) * ((l.dims[2] + c[2] - 1) / c[2]);
      e["path"] = zs->multiscale().levels[L].path;
    } else if (zs) {
      e["built"] = true;
    }
    lv.push_back(e);
  }
  j["levels"] = lv;
  if (zs) {
    const auto& oz = i.metadata.at("ome_zarr");
    j["format"] = "ome-zarr";
    j["channels"] = oz.at("channels");
    j["channel"] = oz.at("channel");
    j["time_steps"] = oz.at("time_steps");
    j["time_step"] = oz.at("time_step");
  }
  j["file_size"] = i.file_bytes;
  double overhead = 0;
  if (auto* s = dynamic_cast<StoreSource*>(&src))
    overhead = 100.0 * (double(s->store().stored_voxels()) / double(s->store().level_voxels()) - 1.0);
  j["ghost_overhead_percent"] = overhead;
  j["metadata"] = i.metadata;
  return j;
}

gridleap::cli::Register reg("info", 20, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto* sub = app.add_subcommand("info", "Describe a store, an OME-Zarr image or a procedural source as JSON");
  auto spec = std::make_shared<std::string>();
  sub->add_option("source", *spec, "STORE.glstore, an OME-Zarr folder or URL (?c=N&t=N) or procedural:NAME?size=N")->required();
  run = [spec] {
    auto src = open_source(*spec, 16ull << 20);
    std::printf("%s\n", info_json(*src).dump(2).c_str());
    return 0;
  };
  return sub;
});

}  // namespace
