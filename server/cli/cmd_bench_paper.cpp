// gridleap bench paper --out DIR: the design reference's studies (Table 1, Figures 4-9, a TF
// change, the hash table size) on what exists here, one JSON file per study.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <set>
#include <sstream>

#include "batch/bench.h"
#include "cli/command.h"
#include "core/error.h"
#include "image/encode.h"
#include "store/importer.h"

namespace {
namespace fs = std::filesystem;
using namespace gridleap;
using namespace gridleap::batch;

struct PaperArgs {
  std::string out, engine = "vulkan", size, only, mni, work;
  std::vector<std::string> datasets;  // replaces the sources of Table 1 and Fig 5
  std::vector<int> render_bricks;     // replaces the render brick sizes of Table 1 and Fig 5
  int frames = 0, threads = 0;
  uint64_t pool_mb = 512, cache_mb = 1024;
  bool quick = false, keep_stores = false;
};

struct Ctx {
  PaperArgs a;
  FrameParams p;
  Engine engine = Engine::Vulkan;
  std::vector<std::string> datasets;  // specs for Table 1
  std::string mandel;                 // the mid-size Mandelbulb of the single-dataset studies
  std::string mandel_small;           // imported into stores for Figures 4, 6-8
  std::vector<int> render_bricks, disk_bricks;
  std::vector<std::string> screens;
  fs::path work;
};

void log(const std::string& s) {
  std::fprintf(stderr, "bench paper: %s\n", s.c_str());
  std::fflush(stderr);
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

RendererConfig config(const Ctx& c, int brick) {
  RendererConfig cfg;
  cfg.engine = c.engine;
  cfg.brick = brick;
  cfg.pool_mb = c.a.pool_mb;
  cfg.threads = c.a.threads;
  return cfg;
}

std::string label(const std::string& spec) {
  auto s = spec.find_last_of('/');
  return s == std::string::npos ? spec : spec.substr(s + 1);
}

// A store of `spec`'s level 0 with disk brick B and the given compression, built once per run.
std::string make_store(Ctx& c, const std::string& spec, int64_t B, const std::string& comp, ImportResult* res = nullptr) {
  std::ostringstream name;
  std::string id = label(spec);
  for (auto& ch : id)
    if (!isalnum(static_cast<unsigned char>(ch))) ch = '_';
  name << id << "_B" << B << "_" << comp << ".glstore";
  fs::path p = c.work / name.str();
  ImportOptions o;
  o.brick = B;
  o.ghost = 1;
  o.compression = comp;
  o.threads = c.a.threads;
  o.progress = false;
  if (fs::exists(p) && !res) return p.string();
  fs::remove_all(p);
  ImportResult r;
  // Procedural fields and stores are read through their level 0; anything else is a volume file.
  bool source = spec.rfind("procedural:", 0) == 0 || fs::path(spec).extension() == ".glstore";
  if (source) {
    SourceReader reader(open_source(spec, 256ull << 20));
    r = import_volume(reader, o, p.string());
  } else {
    r = import_volume(spec, RawOptions{}, o, p.string());
  }
  if (res) *res = r;
  return p.string();
}

// A study's rows so far, written after each one: a long run that is stopped keeps what it
// measured (OUT/<study>.partial.json, removed once the study's file is written).
void checkpoint(const Ctx& c, const char* study, const nlohmann::json& rows) {
  std::string s = nlohmann::json({{"study", study}, {"partial", true}, {"rows", rows}}).dump(1) + "\n";
  write_file_atomic((fs::path(c.a.out) / (std::string(study) + ".partial.json")).string(),
                    std::vector<uint8_t>(s.begin(), s.end()));
}

// One measured row of a study. A combination the device cannot hold (a page table or a ray
// state past its storage-buffer range: Mandelbulb 8192^3 at brick 16, a 4K screen on lavapipe)
// becomes the row's "error", not the end of the study.
template <class Measure>
nlohmann::json row_or_error(nlohmann::json row, Measure measure) {
  try {
    measure(row);
  } catch (const Error& e) {
    row["error"] = e.what();
  }
  return row;
}

nlohmann::json table1(Ctx& c) {
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& ds : c.datasets)
    for (int b : c.render_bricks) {
      log("table1 " + ds + " brick " + std::to_string(b));
      auto src = open_source(ds, c.a.cache_mb << 20);
      rows.push_back(row_or_error({{"dataset", ds}, {"brick", b}, {"source", source_json(*src)}}, [&](nlohmann::json& row) {
        auto r = make_renderer(src, config(c, b));
        auto res = run_scenario(*r, rotation_scenario(c.a.frames), default_tf(), c.p);
        row["summary"] = res.to_json(false)["summary"];
      }));
      checkpoint(c, "table1", rows);
    }
  return {{"study", "table1"}, {"what", "per-frame time against render brick size and dataset, over a rotation"},
          {"rows", rows}};
}

nlohmann::json fig4(Ctx& c) {
  nlohmann::json rows = nlohmann::json::array();
  std::vector<std::string> inputs = {c.mandel_small};
  if (!c.a.mni.empty()) inputs.push_back(c.a.mni);
  for (const auto& in : inputs)
    for (int64_t B : {int64_t(32), int64_t(256)}) {
      std::string store = make_store(c, in, B, "lz4");
      log("fig4 " + label(store));
      auto src = open_source(store, c.a.cache_mb << 20);
      auto r = make_renderer(src, config(c, 32));
      auto res = run_scenario(*r, rotation_scenario(c.a.frames), default_tf(), c.p);
      auto cs = src->cache_stats();
      rows.push_back({{"dataset", label(in)}, {"mode", B == 32 ? "native" : "rebricked"}, {"disk_brick", B},
                      {"render_brick", 32}, {"summary", res.to_json(false)["summary"]},
                      {"cache", {{"hits", cs.hits}, {"misses", cs.misses}, {"io_ms", cs.io_ms},
                                 {"decompress_ms", cs.decompress_ms}}}});
      checkpoint(c, "fig4", rows);
    }
  return {{"study", "fig4"}, {"what", "time per pipeline stage over a rotation, disk bricks native (32) vs rebricked (256 -> 32)"},
          {"rows", rows}};
}

nlohmann::json fig5(Ctx& c) {
  nlohmann::json by_brick = nlohmann::json::array(), by_screen = nlohmann::json::array();
  std::vector<std::string> inputs = {c.mandel};
  if (!c.a.mni.empty()) inputs.push_back(c.a.mni);
  if (!c.a.datasets.empty()) inputs = c.a.datasets;
  for (const auto& ds : inputs) {
    auto src = open_source(ds, c.a.cache_mb << 20);
    uint64_t data = virtual_bytes(src->info());
    for (int b : c.render_bricks)
      for (int zoom = 0; zoom < 2; ++zoom) {
        log("fig5 " + ds + " brick " + std::to_string(b) + (zoom ? " zoom" : " rotation"));
        auto sc = zoom ? zoom_scenario(c.a.frames) : rotation_scenario(c.a.frames);
        by_brick.push_back(row_or_error({{"dataset", ds}, {"brick", b}, {"scenario", sc.name}, {"data_bytes", data}},
                                        [&](nlohmann::json& row) {
          auto r = make_renderer(src, config(c, b));
          auto res = run_scenario(*r, sc, default_tf(), c.p);
          nlohmann::json per_frame = nlohmann::json::array();
          for (auto& f : res.frames) per_frame.push_back(f.total.working_set_bytes);
          row["working_set_bytes"] = per_frame;
          row["working_set_bytes_max"] = res.to_json(false)["summary"]["working_set_bytes_max"];
        }));
        checkpoint(c, "fig5", {{"by_brick", by_brick}, {"by_screen", by_screen}});
      }
    for (const auto& scr : c.screens) {
      log("fig5 " + ds + " screen " + scr);
      FrameParams p = c.p;
      parse_size(scr, &p.width, &p.height, "screen");
      by_screen.push_back(row_or_error(
          {{"dataset", ds}, {"screen", scr}, {"pixels", p.width * p.height}, {"brick", 32}, {"data_bytes", data}},
          [&](nlohmann::json& row) {
            auto r = make_renderer(src, config(c, 32));
            auto res = run_scenario(*r, rotation_scenario(c.a.frames), default_tf(), p);
            row["working_set_bytes_max"] = res.to_json(false)["summary"]["working_set_bytes_max"];
          }));
      checkpoint(c, "fig5", {{"by_brick", by_brick}, {"by_screen", by_screen}});
    }
  }
  return {{"study", "fig5"}, {"what", "working set against brick size (rotation, zoom-in) and screen size, next to the data size"},
          {"by_brick", by_brick}, {"by_screen", by_screen}};
}

nlohmann::json fig6_8(Ctx& c) {
  nlohmann::json rows = nlohmann::json::array();
  auto probe = open_source(c.mandel_small, 64ull << 20);
  uint64_t raw = virtual_bytes(probe->info());
  for (int64_t B : c.disk_bricks)
    for (const char* comp : {"none", "lz4", "zstd"}) {
      log(std::string("fig6-8 import B=") + std::to_string(B) + " " + comp);
      ImportResult ir;
      std::string store = make_store(c, c.mandel_small, B, comp, &ir);
      // I/O: a cold zoom-in through a fresh source (empty cache), render brick min(32, B).
      auto src = open_source(store, c.a.cache_mb << 20);
      int b = int(std::min<int64_t>(32, B));
      auto r = make_renderer(src, config(c, b));
      auto res = run_scenario(*r, zoom_scenario(c.a.frames), default_tf(), c.p);
      auto cs = src->cache_stats();
      double g = 1;
      double analytic = std::pow(double(B + 2 * g) / double(B), 3) - 1;
      rows.push_back({{"disk_brick", B}, {"ghost", 1}, {"compression", comp}, {"raw_level0_bytes", raw},
                      {"store_bytes", ir.output_bytes}, {"input_bytes", ir.input_bytes}, {"bricks", ir.bricks},
                      {"ghost_overhead_analytic", analytic}, {"build_seconds", ir.seconds},
                      {"io_ms", cs.io_ms}, {"decompress_ms", cs.decompress_ms}, {"cache_misses", cs.misses},
                      {"zoom_summary", res.to_json(false)["summary"]}});
      checkpoint(c, "fig6_8", rows);
    }
  return {{"study", "fig6_8"}, {"dataset", c.mandel_small},
          {"what", "ghost overhead (Fig 6), I/O and decompression time of a cold zoom-in (Fig 7), build time (Fig 8) against disk brick size"},
          {"rows", rows}};
}

nlohmann::json fig9(Ctx& c) {
  nlohmann::json rows = nlohmann::json::array();
  auto src = open_source(c.mandel, c.a.cache_mb << 20);
  Camera cam = rotation_scenario(8).cameras[1];
  for (Strategy s : {Strategy::Greedy, Strategy::Global}) {
    const char* name = s == Strategy::Greedy ? "greedy" : "global";
    log(std::string("fig9 ") + name);
    FrameParams p = c.p;
    p.strategy = s;
    // A table smaller than one pass's requests, as in the paper's figure: the strategies differ
    // only in which requests win the table's slots.
    RendererConfig cfg = config(c, 32);
    cfg.hash_size = 128;
    auto r = make_renderer(src, cfg);
    std::vector<ImageRGBA> imgs;
    FrameRecord f = timed_frame(*r, cam, default_tf(), p, &imgs);
    score_passes(f, imgs);
    nlohmann::json psnr = nlohmann::json::array(), dropped = nlohmann::json::array(), ends = nlohmann::json::array();
    for (size_t i = 0; i < imgs.size(); ++i) {
      psnr.push_back(db_json(f.pass_psnr_db[i]));
      dropped.push_back(f.per_pass[i].requests_dropped);
      ends.push_back(f.pass_end_ms[i]);
    }
    rows.push_back({{"strategy", name}, {"hash_size", cfg.hash_size}, {"converged", f.converged}, {"passes", f.passes}, {"wall_ms", f.wall_ms},
                    {"psnr_vs_converged", psnr}, {"pass_end_ms", ends}, {"requests_dropped", dropped},
                    {"within_30db_ms", f.within_db_ms(30)}});
  }
  return {{"study", "fig9"}, {"dataset", c.mandel},
          {"what", "greedy vs global requests: passes to convergence, PSNR of each pass against the converged frame "
                   "(over the pixels the volume covers)"},
          {"rows", rows}};
}

TransferFunction tf_b() {
  TransferFunction t;
  t.colors = {{0, 0.1, 0.2, 0.8}, {0.5, 0.9, 0.6, 0.2}, {1, 1, 1, 1}};
  t.opacity = {{0, 0}, {0.35, 0}, {0.6, 0.6}, {1, 1}};
  return t;
}

nlohmann::json tf_change(Ctx& c) {
  auto src = open_source(c.mandel, c.a.cache_mb << 20);
  Camera cam = rotation_scenario(8).cameras[1];
  log("tf_change warm");
  auto r = make_renderer(src, config(c, 32));
  FrameRecord a = timed_frame(*r, cam, default_tf(), c.p);
  // The paper's baseline: the same camera and TF again on the warm renderer (its ~380 ms
  // against ~2300 ms after the change).
  FrameRecord unchanged = timed_frame(*r, cam, default_tf(), c.p);
  FrameRecord warm = timed_frame(*r, cam, tf_b(), c.p);
  log("tf_change cold");
  auto t0 = std::chrono::steady_clock::now();
  auto src2 = open_source(c.mandel, c.a.cache_mb << 20);
  auto r2 = make_renderer(src2, config(c, 32));
  double init = ms_since(t0);
  FrameRecord cold = timed_frame(*r2, cam, tf_b(), c.p);
  return {{"study", "tf_change"}, {"dataset", c.mandel}, {"tf_before", tf_digest(default_tf())}, {"tf_after", tf_digest(tf_b())},
          {"first_tf", a.to_json(false)}, {"warm_unchanged", unchanged.to_json(false)},
          {"after_change", warm.to_json(false)}, {"cold_start", cold.to_json(false)}, {"cold_init_ms", init},
          {"change_over_unchanged", warm.wall_ms / std::max(unchanged.wall_ms, 1e-3)},
          {"cold_over_change", (cold.wall_ms + init) / std::max(warm.wall_ms, 1e-3)},
          {"what", "time to convergence after a TF change (warm pool) against the warm unchanged frame of the same "
                   "camera and against a cold start with the new TF"}};
}

nlohmann::json hash_size(Ctx& c) {
  nlohmann::json rows = nlohmann::json::array();
  auto src = open_source(c.mandel, c.a.cache_mb << 20);
  Camera cam = rotation_scenario(8).cameras[1];
  for (uint32_t h : {8u, 32u, 128u, 512u, 2048u, 8192u}) {
    log("hash_size " + std::to_string(h));
    RendererConfig cfg = config(c, 32);
    cfg.hash_size = h;
    auto r = make_renderer(src, cfg);
    FrameRecord f = timed_frame(*r, cam, default_tf(), c.p);
    rows.push_back({{"hash_size", h}, {"converged", f.converged}, {"passes", f.passes}, {"wall_ms", f.wall_ms},
                    {"requests_dropped", f.total.requests_dropped}, {"bricks_requested", f.total.bricks_requested},
                    {"bricks_loaded", f.total.bricks_loaded}});
    checkpoint(c, "hash_size", rows);
  }
  return {{"study", "hash_size"}, {"dataset", c.mandel},
          {"what", "missing-brick hash table size against dropped requests and passes to convergence (cold frame)"},
          {"rows", rows}};
}

gridleap::cli::Register reg("bench-paper", 81, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto a = std::make_shared<PaperArgs>();
  auto* sub = gridleap::cli::bench_group(app)->add_subcommand(
      "paper", "The design reference's studies (Table 1, Figs 4-9, TF change, hash size), JSON per study");
  sub->add_option("--out", a->out, "folder for the JSON files")->required();
  sub->add_flag("--quick", a->quick, "small datasets, screens and rotations (minutes on a laptop)");
  sub->add_option("--engine", a->engine, "vulkan | reference")->capture_default_str();
  sub->add_option("--size", a->size, "viewport WxH (default 1920x1080; --quick 320x180)");
  sub->add_option("--frames", a->frames, "frames per rotation or zoom (default 36; --quick 4)");
  sub->add_option("--only", a->only, "comma-separated studies: table1,fig4,fig5,fig6_8,fig9,tf_change,hash_size");
  sub->add_option("--datasets", a->datasets, "comma-separated sources for Table 1 and Figure 5 instead of the MNI volume and the default ones")
      ->delimiter(',');
  sub->add_option("--render-bricks", a->render_bricks, "comma-separated render brick sizes (16, 32, 64) for Table 1 and Figure 5")
      ->delimiter(',');
  sub->add_option("--mni", a->mni, "the MNI volume (store or NIfTI); default data/stores/mni152_t1.glstore if present");
  sub->add_option("--work", a->work, "folder for the stores the studies build (default OUT/stores)");
  sub->add_option("--pool-mb", a->pool_mb, "GPU brick pool")->capture_default_str();
  sub->add_option("--cache-mb", a->cache_mb, "host cache")->capture_default_str();
  sub->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  sub->add_flag("--keep-stores", a->keep_stores, "keep the stores built for Figures 4 and 6-8");
  run = [a] {
    Ctx c;
    c.a = *a;
    c.engine = parse_engine(a->engine);
    if (c.a.frames <= 0) c.a.frames = a->quick ? 4 : 36;
    std::string size = !a->size.empty() ? a->size : (a->quick ? "320x180" : "1920x1080");
    parse_size(size, &c.p.width, &c.p.height, "--size");
    if (c.a.mni.empty() && fs::exists("data/stores/mni152_t1.glstore")) c.a.mni = "data/stores/mni152_t1.glstore";
    if (a->quick) {
      c.datasets = {"procedural:mandelbulb?size=256", "procedural:marschner-lobb?size=64"};
      c.mandel = "procedural:mandelbulb?size=256";
      c.mandel_small = "procedural:mandelbulb?size=128";
      c.render_bricks = {16, 32};
      c.disk_bricks = {16, 32, 64, 128};
      c.screens = {"160x90", "320x180", "640x360"};
    } else {
      c.datasets = {"procedural:mandelbulb?size=1024", "procedural:mandelbulb?size=4096",
                    "procedural:mandelbulb?size=8192", "procedural:marschner-lobb?size=256"};
      c.mandel = "procedural:mandelbulb?size=1024";
      c.mandel_small = "procedural:mandelbulb?size=512";
      c.render_bricks = {16, 32, 64};
      c.disk_bricks = {16, 32, 64, 128, 256};
      c.screens = {"480x270", "960x540", "1920x1080", "3840x2160"};
    }
    if (!a->datasets.empty()) c.datasets = a->datasets;
    if (!a->render_bricks.empty()) {
      for (int b : a->render_bricks)
        if (b != 16 && b != 32 && b != 64)
          throw UsageError("--render-bricks: " + std::to_string(b) + " is not 16, 32 or 64");
      c.render_bricks = a->render_bricks;
    }
    if (!c.a.mni.empty() && a->datasets.empty()) c.datasets.insert(c.datasets.begin(), c.a.mni);
    fs::create_directories(a->out);
    c.work = a->work.empty() ? fs::path(a->out) / "stores" : fs::path(a->work);
    fs::create_directories(c.work);
    std::vector<std::pair<std::string, std::function<nlohmann::json(Ctx&)>>> studies = {
        {"table1", table1}, {"fig4", fig4}, {"fig5", fig5}, {"fig6_8", fig6_8},
        {"fig9", fig9}, {"tf_change", tf_change}, {"hash_size", hash_size}};
    std::set<std::string> only;
    if (!a->only.empty()) {
      std::stringstream ss(a->only);
      std::string s;
      while (std::getline(ss, s, ',')) {
        bool known = false;
        for (auto& st : studies) known = known || st.first == s;
        if (!known) throw UsageError("--only: unknown study '" + s + "'");
        only.insert(s);
      }
    }
    int failed = 0;
    for (auto& [name, fn] : studies) {
      if (!only.empty() && !only.count(name)) continue;
      auto t0 = std::chrono::steady_clock::now();
      nlohmann::json j;
      try {
        j = fn(c);
      } catch (const Error& e) {
        // One study failing (a store that cannot be built, a device lost) leaves the others' figures.
        j = {{"study", name}, {"error", e.what()}};
        ++failed;
        log(name + " failed: " + e.what());
      }
      j["machine"] = machine_json();
      j["config"] = {{"engine", a->engine}, {"size", size}, {"frames", c.a.frames}, {"quick", a->quick},
                     {"pool_mb", a->pool_mb}, {"cache_mb", a->cache_mb}};
      j["seconds"] = ms_since(t0) / 1000;
      j["peak_rss_bytes"] = peak_rss_bytes();
      std::string s = j.dump(1) + "\n";
      write_file_atomic((fs::path(a->out) / (name + ".json")).string(), std::vector<uint8_t>(s.begin(), s.end()));
      // A failed study keeps its checkpoint: the rows it measured before failing.
      std::error_code ec;
      if (!j.contains("error")) fs::remove(fs::path(a->out) / (name + ".partial.json"), ec);
      std::printf("%s\n", nlohmann::json({{"study", name}, {"file", (fs::path(a->out) / (name + ".json")).string()},
                                          {"seconds", j["seconds"]}, {"ok", !j.contains("error")}}).dump().c_str());
      std::fflush(stdout);
    }
    if (!a->keep_stores && a->work.empty()) fs::remove_all(c.work);
    return failed ? 1 : 0;
  };
  return sub;
});

}  // namespace
