// gridleap render SOURCE -o OUT.png|.exr|.jpg [options]: one converged frame to a file.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/command.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/tf.h"
#include "image/encode.h"
#include "render/frame_renderer.h"
#include "render/render_params.h"
#include "store/brick_source.h"
#include "store/transport_figures.h"

namespace {

struct RenderArgs {
  std::string source, out, camera, tf, size = "512x512", engine = "vulkan", strategy = "greedy";
  std::string background = "0,0,0", stats, debug = "none", pool_layout = "auto";
  bool full_res = false, shading = false, validation = false;
  int brick = 32, max_passes = 1000, device = -1, quality = 90, preview = gridleap::kColdPreview;
  uint64_t pool_mb = 256, cache_mb = 1024;
  uint32_t hash_size = 4096;
  double step = 0.5, ert = 0.99, pixel_error = 1.0;
  // Modes (rendering model sections 8-11), handed to the render parameters' parser by their
  // JSON names.
  std::string mode = "dvr", iso, crop, slice_origin, slice_right, slice_up, slice_width;
  std::vector<std::string> clip;
  bool jitter = false;
};

// A JSON file as the user gave it; any problem is a one-line error naming the file.
nlohmann::json read_json_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw gridleap::Error(path + ": cannot open: " + std::strerror(errno));
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw gridleap::Error(path + ": invalid JSON: " + e.what());
  }
}

void parse_size(const std::string& s, int* w, int* h) {
  int a = 0, b = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &a, &x, &b, &extra) != 3 || (x != 'x' && x != 'X') ||
      a < 1 || b < 1 || a > 16384 || b > 16384)
    throw gridleap::UsageError("--size: expected WxH with 1 <= W, H <= 16384, got '" + s + "'");
  *w = a;
  *h = b;
}

void parse_background(const std::string& s, float bg[3]) {
  double v[3];
  char extra = 0;
  if (std::sscanf(s.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &extra) != 3)
    throw gridleap::UsageError("--background: expected R,G,B, got '" + s + "'");
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(v[i]) || v[i] < 0 || v[i] > 1)
      throw gridleap::UsageError("--background: each of R,G,B must be in [0, 1]");
    bg[i] = float(v[i]);
  }
}

// "1,2,3" as a JSON array of numbers; a part that is not a number stays a string, which the
// parameters' parser then names ("crop[2]: not a number"). A wrong count is the flag's error.
nlohmann::json number_list(const std::string& s, size_t n, const std::string& flag, const char* form) {
  nlohmann::json out = nlohmann::json::array();
  size_t start = 0;
  for (;;) {
    size_t comma = s.find(',', start);
    std::string part = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    double v = std::strtod(part.c_str(), &end);
    if (!part.empty() && end && *end == 0)
      out.push_back(v);
    else
      out.push_back(part);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (out.size() != n) throw gridleap::UsageError(flag + ": expected " + form + ", got '" + s + "'");
  return out;
}

// The mode flags as the render parameters' JSON (mode, iso, clip, crop, jitter, slice).
nlohmann::json mode_json(const RenderArgs& a) {
  nlohmann::json j = {{"mode", a.mode}};
  if (!a.iso.empty()) j["iso"] = number_list(a.iso, 1, "--iso", "a number")[0];
  if (!a.clip.empty()) {
    j["clip"] = nlohmann::json::array();
    for (const auto& c : a.clip) {
      auto v = number_list(c, 4, "--clip", "NX,NY,NZ,D");
      j["clip"].push_back({{"normal", {v[0], v[1], v[2]}}, {"offset", v[3]}});
    }
  }
  if (!a.crop.empty()) j["crop"] = number_list(a.crop, 6, "--crop", "U0X,U0Y,U0Z,U1X,U1Y,U1Z");
  if (a.jitter) j["jitter"] = true;
  bool any_slice = !a.slice_origin.empty() || !a.slice_right.empty() || !a.slice_up.empty() || !a.slice_width.empty();
  if (any_slice) {
    if (a.slice_width.empty()) throw gridleap::UsageError("--slice-width: required by a slice");
    j["slice"] = {{"origin", a.slice_origin.empty() ? nlohmann::json::array({0, 0, 0}) : number_list(a.slice_origin, 3, "--slice-origin", "X,Y,Z")},
                  {"right", a.slice_right.empty() ? nlohmann::json::array({1, 0, 0}) : number_list(a.slice_right, 3, "--slice-right", "X,Y,Z")},
                  {"up", a.slice_up.empty() ? nlohmann::json::array({0, 1, 0}) : number_list(a.slice_up, 3, "--slice-up", "X,Y,Z")},
                  {"width", number_list(a.slice_width, 1, "--slice-width", "a number")[0]}};
  }
  return j;
}

int run_render(const RenderArgs& a) {
  using namespace gridleap;
  ImageFormat fmt = parse_image_format(a.out);
  FrameParams p;
  parse_size(a.size, &p.width, &p.height);
  float bg[3];
  parse_background(a.background, bg);
  p.preview = a.preview;
  p.progressive = false;  // only the converged frame is written (an unconverged last pass completes its rays)
  p.strategy = a.strategy == "global" ? Strategy::Global : Strategy::Greedy;
  p.debug = a.debug == "classification" ? DebugView::Classification
            : a.debug == "lod"          ? DebugView::Lod
                                        : DebugView::None;
  // The flags become the render parameters' JSON, checked by the one parser (errors name the
  // parameter: "iso: not a number").
  nlohmann::json j = mode_json(a);
  j["step"] = a.step;
  j["ert"] = a.ert;
  j["pixel_error"] = a.pixel_error;
  j["shading"] = a.shading;
  j["full_res"] = a.full_res;
  j["max_passes"] = a.max_passes;
  RenderSpec spec;
  spec.frame = p;
  apply_render_json(j, spec);
  p = spec.frame;

  // Bad files are run-time errors (exit 1), named with the field at fault.
  Camera cam = default_camera();
  if (!a.camera.empty()) {
    auto j = read_json_file(a.camera);
    try {
      cam = camera_from_json(j, a.camera);
    } catch (const UsageError& e) {
      throw Error(e.what());
    }
  }
  TransferFunction tf = default_tf();
  if (!a.tf.empty()) {
    auto j = read_json_file(a.tf);
    try {
      tf = tf_from_json(j, a.tf);
    } catch (const UsageError& e) {
      throw Error(e.what());
    }
  }

  RendererConfig cfg;
  cfg.final_only_frames = true;
  cfg.engine = a.engine == "reference" ? Engine::Reference : Engine::Vulkan;
  cfg.brick = a.brick;
  cfg.pool_mb = a.pool_mb;
  cfg.pool_layout = parse_pool_layout(a.pool_layout, "--pool-layout");
  cfg.hash_size = a.hash_size;
  cfg.device = a.device;
  cfg.validation = a.validation;

  auto src = open_source(a.source, a.cache_mb << 20);
  auto renderer = make_renderer(src, cfg);
  FrameStats st = render_frame(*renderer, cam, tf, p);

  ExrExtras extras;
  if (fmt == ImageFormat::Exr) {
    extras.layers["depth"] = renderer->depth_layer();
    extras.layers["lod"] = renderer->lod_layer();
    extras.layers["classification"] = renderer->class_layer();
    extras.attributes["gridleap.source"] = a.source;
    extras.attributes["gridleap.engine"] = a.engine;
    extras.attributes["gridleap.camera"] = camera_to_json(cam).dump();
    extras.attributes["gridleap.tf"] = tf_to_json(tf).dump();
    extras.attributes["gridleap.converged"] = st.converged ? "true" : "false";
    extras.attributes["gridleap.passes"] = std::to_string(st.passes);
    extras.attributes["gridleap.version"] = GRIDLEAP_VERSION;
  }
  write_file_atomic(a.out, encode_image(renderer->image(), fmt, bg, a.quality, extras));
  if (!a.stats.empty()) {
    auto j = st.to_json();
    CacheStats cs = src->cache_stats();
    if (cs.fetch_requests > 0)
      j["transport"] = transport_json(cs);
    if (auto d = disk_cache_json(); !d.is_null()) j["disk_cache"] = d;
    std::string s = j.dump(2) + "\n";
    write_file_atomic(a.stats, std::vector<uint8_t>(s.begin(), s.end()));
  }
  if (!st.converged)
    std::fprintf(stderr, "gridleap render: stopped after %d passes before converging\n", st.passes);
  return 0;
}

gridleap::cli::Register reg("render", 30, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto a = std::make_shared<RenderArgs>();
  auto* sub = app.add_subcommand("render", "Render one converged frame to PNG, JPEG or EXR");
  sub->add_option("source", a->source, "store path or procedural:NAME?size=N")->required();
  sub->add_option("-o,--output", a->out, "output image: .png, .jpg/.jpeg or .exr")->required();
  sub->add_option("--camera", a->camera, "camera JSON (default: a view of the whole volume)");
  sub->add_option("--tf", a->tf, "transfer function JSON or ParaView preset (default: grey ramp)");
  sub->add_option("--size", a->size, "image size WxH")->capture_default_str();
  sub->add_option("--engine", a->engine, "vulkan or reference")
      ->check(CLI::IsMember({"vulkan", "reference"}))
      ->capture_default_str();
  sub->add_flag("--full-res", a->full_res, "force level 0 everywhere");
  sub->add_option("--brick", a->brick, "render brick edge")
      ->check(CLI::IsMember({16, 32, 64}))
      ->capture_default_str();
  sub->add_option("--pool-mb", a->pool_mb, "GPU brick pool, MiB")->capture_default_str();
  sub->add_option("--pool-layout", a->pool_layout, "brick pool layout: auto, buffer (texel buffer) or atlas (3D image)")
      ->check(CLI::IsMember({"auto", "buffer", "atlas"}))
      ->capture_default_str();
  sub->add_option("--cache-mb", a->cache_mb, "host cache of decoded bricks, MiB")
      ->capture_default_str();
  sub->add_option("--hash-size", a->hash_size, "entries of the missing-brick table")
      ->check(CLI::Range(1u, 1u << 26))
      ->capture_default_str();
  sub->add_option("--strategy", a->strategy, "request strategy: greedy or global")
      ->check(CLI::IsMember({"greedy", "global"}))
      ->capture_default_str();
  sub->add_option("--step", a->step, "sample spacing in finest voxels")->capture_default_str();
  sub->add_option("--ert", a->ert, "early ray termination threshold")->capture_default_str();
  sub->add_option("--pixel-error", a->pixel_error, "level-of-detail error bound, pixels")
      ->capture_default_str();
  sub->add_flag("--shading", a->shading, "Blinn-Phong head-light shading");
  sub->add_option("--mode", a->mode, "compositing: dvr, mip, minip or iso")
      ->check(CLI::IsMember({"dvr", "mip", "minip", "iso"}))
      ->capture_default_str();
  sub->add_option("--iso", a->iso, "isosurface value of --mode iso, data units");
  sub->add_option("--clip", a->clip, "clip plane NX,NY,NZ,D (world; keeps n.p <= D); repeat for up to 6")
      ->allow_extra_args(false);
  sub->add_option("--crop", a->crop, "crop box U0X,U0Y,U0Z,U1X,U1Y,U1Z in texture coordinates");
  sub->add_flag("--jitter", a->jitter, "shift each pixel's samples by a hash of the pixel (no wood grain)");
  sub->add_option("--slice-origin", a->slice_origin, "slice instead of rays: the plane's centre X,Y,Z (world)");
  sub->add_option("--slice-right", a->slice_right, "slice: unit vector along the image's rows (default 1,0,0)");
  sub->add_option("--slice-up", a->slice_up, "slice: unit vector up the image, orthogonal to right (default 0,1,0)");
  sub->add_option("--slice-width", a->slice_width, "slice: world width of the image (gives a slice)");
  sub->add_option("--preview", a->preview,
                  "first pass at 1/N of the size: a fast coarse picture whose requests page in the bricks; 0: none")
      ->capture_default_str();
  sub->add_option("--max-passes", a->max_passes, "passes before giving up on convergence")
      ->capture_default_str();
  sub->add_option("--background", a->background, "PNG/JPEG background R,G,B in [0, 1]")
      ->capture_default_str();
  sub->add_option("--quality", a->quality, "JPEG quality")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  sub->add_option("--stats", a->stats, "write frame statistics JSON here");
  sub->add_option("--debug", a->debug, "debug view: classification or lod")
      ->check(CLI::IsMember({"none", "classification", "lod"}));
  sub->add_option("--device", a->device, "Vulkan physical device index (default: best)");
  sub->add_flag("--validation", a->validation, "enable Vulkan validation; messages fail the frame");
  run = [a] { return run_render(*a); };
  return sub;
});

}  // namespace
