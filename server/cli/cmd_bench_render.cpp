// gridleap bench render: the paper's rotation and zoom-in scenarios, JSON with per-stage times,
// the working set and the peak RSS of the process.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>

#include "batch/bench.h"
#include "cli/command.h"
#include "core/error.h"
#include "image/encode.h"
#include "render/render_params.h"
#include "store/transport_figures.h"

namespace {

struct BenchRenderArgs {
  std::string source = "procedural:mandelbulb?size=1024", size = "1920x1080", engine = "vulkan",
              scenario = "both", strategy = "greedy", tf, out, dump_raw, first_image, pool_layout = "auto";
  int brick = 32, frames = 12, max_passes = 1000, threads = 0, preview = 0;
  bool final_only = false;
  uint64_t pool_mb = 256, cache_mb = 1024;
  uint32_t hash_size = 4096;
  double step = 0.5, pixel_error = 1.0, ert = 0.99;
  bool full_res = false, shading = false, per_pass = false, pass_psnr = false;
  std::string mode = "dvr", iso, modes_json;  // rendering model sections 8-11
};

gridleap::cli::Register reg("bench-render", 80, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto a = std::make_shared<BenchRenderArgs>();
  auto* sub = gridleap::cli::bench_group(app)->add_subcommand(
      "render", "Rotation and zoom-in (paper section 4.1): per-stage times, working set, peak RSS");
  sub->add_option("--source", a->source, "store path or procedural source")->capture_default_str();
  sub->add_option("--size", a->size, "viewport WxH")->capture_default_str();
  sub->add_option("--brick", a->brick, "render brick edge")->check(CLI::IsMember({16, 32, 64}))->capture_default_str();
  sub->add_option("--pool-mb", a->pool_mb, "GPU brick pool")->capture_default_str();
  sub->add_option("--pool-layout", a->pool_layout, "auto | buffer | atlas")
      ->check(CLI::IsMember({"auto", "buffer", "atlas"}))
      ->capture_default_str();
  sub->add_option("--cache-mb", a->cache_mb, "host cache of decoded disk bricks")->capture_default_str();
  sub->add_option("--hash-size", a->hash_size, "missing-brick hash table entries")->capture_default_str();
  sub->add_option("--frames", a->frames, "frames per scenario")->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--engine", a->engine, "vulkan | reference")->capture_default_str();
  sub->add_option("--scenario", a->scenario, "rotation | zoom | both")->check(CLI::IsMember({"rotation", "zoom", "both"}))->capture_default_str();
  sub->add_option("--strategy", a->strategy, "greedy | global")->capture_default_str();
  sub->add_option("--step", a->step, "sample step in finest voxels")->capture_default_str();
  sub->add_option("--pixel-error", a->pixel_error, "LOD error bound in pixels")->capture_default_str();
  sub->add_option("--ert", a->ert, "early ray termination threshold")->capture_default_str();
  sub->add_option("--preview", a->preview, "each frame's first pass at 1/N of the size; 0: none")->capture_default_str();
  sub->add_flag("--final-only", a->final_only,
                 "use only converged frames, as render and batch do: unfinished passes' images are incomplete and cheaper");
  sub->add_option("--max-passes", a->max_passes, "passes per frame at most")->capture_default_str();
  sub->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  sub->add_option("--tf", a->tf, "transfer function JSON (default: grey ramp)");
  sub->add_flag("--full-res", a->full_res, "force level 0");
  sub->add_flag("--shading", a->shading, "Blinn-Phong shading");
  sub->add_option("--mode", a->mode, "dvr | mip | minip | iso")
      ->check(CLI::IsMember({"dvr", "mip", "minip", "iso"}))
      ->capture_default_str();
  sub->add_option("--iso", a->iso, "isosurface value of --mode iso, data units");
  sub->add_option("--modes-json", a->modes_json,
                  "render parameters of the modes as JSON (mode, iso, clip, crop, jitter, slice), e.g. a slice");
  sub->add_flag("--per-pass", a->per_pass, "include every pass's stats");
  sub->add_flag("--pass-psnr", a->pass_psnr,
                "score each pass's picture against its frame's converged one (covered pixels): times to 30 dB; "
                "the pictures kept add to the peak RSS");
  sub->add_option("--first-image", a->first_image, "write the first frame's converged image here (PNG/EXR)");
  sub->add_option("--dump-raw", a->dump_raw, "write level 0 as raw (x fastest) and exit (for bench/peers)");
  sub->add_option("-o,--out", a->out, "write the JSON here instead of stdout");
  run = [a] {
    using namespace gridleap;
    using namespace gridleap::batch;
    auto t_open = std::chrono::steady_clock::now();
    auto src = open_source(a->source, a->cache_mb << 20);
    if (!a->dump_raw.empty()) {
      dump_raw(*src, a->dump_raw);
      nlohmann::json j = source_json(*src);
      j["raw"] = a->dump_raw;
      std::puts(j.dump(1).c_str());
      return 0;
    }
    FrameParams p;
    parse_size(a->size, &p.width, &p.height, "--size");
    p.step = a->step;
    p.pixel_error = a->pixel_error;
    p.ert = a->ert;
    p.full_res = a->full_res;
    p.shading = a->shading;
    p.max_passes = a->max_passes;
    p.preview = a->preview;
    p.progressive = !a->final_only;
    p.strategy = parse_strategy(a->strategy);
    {
      nlohmann::json mj = {{"mode", a->mode}};
      if (!a->iso.empty()) {
        char* end = nullptr;
        double v = std::strtod(a->iso.c_str(), &end);
        mj["iso"] = end && *end == 0 ? nlohmann::json(v) : nlohmann::json(a->iso);
      }
      if (!a->modes_json.empty()) {
        try {
          mj.update(nlohmann::json::parse(a->modes_json));
        } catch (const nlohmann::json::exception& e) {
          throw UsageError(std::string("--modes-json: not valid JSON (") + e.what() + ")");
        }
      }
      apply_mode_json(mj, p.modes);
    }
    RendererConfig cfg;
    cfg.final_only_frames = a->final_only;
    cfg.engine = parse_engine(a->engine);
    cfg.brick = a->brick;
    cfg.pool_mb = a->pool_mb;
    cfg.pool_layout = parse_pool_layout(a->pool_layout, "--pool-layout");
    cfg.hash_size = a->hash_size;
    cfg.threads = a->threads;
    TransferFunction tf = default_tf();
    if (!a->tf.empty()) {
      std::ifstream in(a->tf);
      if (!in) throw UsageError(a->tf + ": cannot open");
      nlohmann::json tj;
      try {
        tj = nlohmann::json::parse(in);
      } catch (const nlohmann::json::exception& e) {
        throw UsageError(a->tf + ": not valid JSON (" + std::string(e.what()) + ")");
      }
      tf = tf_from_json(tj, a->tf);
    }
    double open_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_open).count();
    auto t_init = std::chrono::steady_clock::now();
    auto r = make_renderer(src, cfg);
    double init_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_init).count();

    nlohmann::json out;
    out["bench"] = "render";
    out["machine"] = machine_json();
    out["source"] = source_json(*src);
    out["config"] = {{"engine", a->engine}, {"size", a->size}, {"brick", a->brick}, {"pool_mb", a->pool_mb}, {"pool_layout", a->pool_layout},
                     {"cache_mb", a->cache_mb}, {"hash_size", a->hash_size}, {"frames", a->frames},
                     {"step", a->step}, {"pixel_error", a->pixel_error}, {"ert", a->ert},
                     {"full_res", a->full_res}, {"shading", a->shading}, {"strategy", a->strategy},
                     {"max_passes", a->max_passes}, {"preview", a->preview}, {"final_only", a->final_only}, {"pass_psnr", a->pass_psnr}, {"tf_digest", tf_digest(tf)},
                     {"modes", mode_to_json(p.modes)}};
    out["open_ms"] = open_ms;
    out["renderer_init_ms"] = init_ms;
    out["scenarios"] = nlohmann::json::array();
    std::vector<Scenario> scen;
    if (a->scenario != "zoom") scen.push_back(rotation_scenario(a->frames));
    if (a->scenario != "rotation") scen.push_back(zoom_scenario(a->frames));
    bool all_converged = true;
    for (size_t s = 0; s < scen.size(); ++s) {
      ScenarioResult res = run_scenario(*r, scen[s], tf, p, a->pass_psnr);
      for (auto& f : res.frames) all_converged = all_converged && f.converged;
      out["scenarios"].push_back(res.to_json(a->per_pass));
      if (s == 0 && !a->first_image.empty()) {
        // The last frame is what the renderer holds now: render frame 0 again (warm) to save it.
        timed_frame(*r, scen[0].cameras[0], tf, p);
        float bg[3] = {0, 0, 0};
        write_file_atomic(a->first_image, encode_image(r->image(), parse_image_format(a->first_image), bg));
      }
    }
    auto cs = src->cache_stats();
    out["cache"] = {{"hits", cs.hits}, {"misses", cs.misses}, {"evictions", cs.evictions},
                    {"bytes", cs.bytes}, {"capacity", cs.capacity}, {"io_ms", cs.io_ms},
                    {"decompress_ms", cs.decompress_ms}};
    out["transport"] = transport_json(cs);
    if (auto d = disk_cache_json(); !d.is_null()) out["disk_cache"] = d;
    out["all_converged"] = all_converged;
    out["peak_rss_bytes"] = peak_rss_bytes();
    out["peak_rss_mb"] = double(peak_rss_bytes()) / (1 << 20);
    std::string s = out.dump(1) + "\n";
    if (a->out.empty())
      std::fputs(s.c_str(), stdout);
    else
      write_file_atomic(a->out, std::vector<uint8_t>(s.begin(), s.end()));
    return 0;
  };
  return sub;
});

}  // namespace
