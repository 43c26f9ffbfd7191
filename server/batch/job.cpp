#include "batch/job.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validator.hpp>

#include "batch_schema.h"
#include "core/error.h"
#include "render/render_params.h"

namespace gridleap::batch {
namespace {

constexpr double kPi = 3.14159265358979323846;

// valijson's context looks like {"<root>", "[camera_path]", "[orbit]", "[frames]"} or "[0]" for
// array items; a user reads camera_path.orbit.frames or tf_keyframes[0].frame.
std::string json_path(const std::vector<std::string>& ctx) {
  std::string out;
  for (const auto& c : ctx) {
    if (c == "<root>") continue;
    std::string name = c;
    if (name.size() >= 2 && name.front() == '[' && name.back() == ']') name = name.substr(1, name.size() - 2);
    bool index = !name.empty() && std::all_of(name.begin(), name.end(), ::isdigit);
    if (index)
      out += "[" + name + "]";
    else
      out += (out.empty() ? "" : ".") + name;
  }
  return out.empty() ? "(top level)" : out;
}

glm::dvec3 vec3(const nlohmann::json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

template <class T>
T get_or(const nlohmann::json& j, const char* key, T fallback) {
  return j.contains(key) ? j[key].get<T>() : fallback;
}

}  // namespace

void validate_job_schema(const nlohmann::json& j, const std::string& where) {
  // The schema is parsed per call: it is small, and a cached parse would be a function-local static.
  nlohmann::json schema_doc = nlohmann::json::parse(kJobSchema);
  valijson::Schema schema;
  valijson::SchemaParser parser;
  valijson::adapters::NlohmannJsonAdapter schema_adapter(schema_doc);
  parser.populateSchema(schema_adapter, schema);
  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter target(j);
  if (validator.validate(schema, target, &results)) return;
  // The deepest error names the field itself; the errors above it only repeat that a child failed.
  valijson::ValidationResults::Error best, e;
  size_t depth = 0;
  bool have = false;
  while (results.popError(e)) {
    if (!have || e.context.size() > depth) {
      best = e;
      depth = e.context.size();
      have = true;
    }
  }
  std::string msg = have ? best.description : "does not match the job schema";
  std::string path = json_path(best.context);
  // valijson words two common cases from the parent object; name the field itself instead.
  auto quoted = [&](const std::string& needle) -> std::string {
    if (msg.find(needle) == std::string::npos) return "";
    auto q2 = msg.rfind('\'');
    if (q2 == std::string::npos || q2 == 0) return "";
    auto q1 = msg.rfind('\'', q2 - 1);
    if (q1 == std::string::npos) return "";
    return msg.substr(q1 + 1, q2 - q1 - 1);
  };
  std::string field;
  if (!(field = quoted("Missing required property")).empty()) {
    path = (path == "(top level)" ? "" : path + ".") + field;
    msg = "required field is missing";
  } else if (!(field = quoted("could not be validated using 'properties'")).empty()) {
    path = (path == "(top level)" ? "" : path + ".") + field;
    msg = "unknown field";
  } else if (msg.find("not permitted by 'type'") != std::string::npos) {
    std::string ptr;
    for (const auto& c : best.context)
      if (c != "<root>") ptr += "/" + (c.size() >= 2 && c.front() == '[' ? c.substr(1, c.size() - 2) : c);
    std::string got;
    try {
      got = j.at(nlohmann::json::json_pointer(ptr)).type_name();
    } catch (const nlohmann::json::exception&) {
    }
    msg = "wrong type" + (got.empty() ? std::string() : " (a " + got + ")") + ", see proto/batch-job.schema.json";
  }
  throw UsageError(where + ": " + path + ": " + msg);
}

std::vector<Camera> orbit_path(const Orbit& o) {
  glm::dvec3 a = glm::normalize(o.axis);
  // Frame 0 looks at the target from -y (for a z axis), as the default camera does.
  glm::dvec3 ref = std::abs(a.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  glm::dvec3 e1 = glm::normalize(glm::cross(ref, a));
  glm::dvec3 e2 = glm::cross(a, e1);
  double el = o.elevation * kPi / 180;
  std::vector<Camera> out;
  for (int i = 0; i < o.frames; ++i) {
    double az = (o.start + o.degrees * i / o.frames) * kPi / 180;
    glm::dvec3 dir = std::cos(el) * (std::cos(az) * e1 + std::sin(az) * e2) + std::sin(el) * a;
    Camera c;
    c.target = o.target;
    c.eye = o.target + o.distance * dir;
    c.up = a;
    c.fov_y = o.fov_y;
    c.height = o.height;
    c.projection = o.projection;
    out.push_back(c);
  }
  return out;
}

std::vector<Camera> zoom_path(const Zoom& z) {
  glm::dvec3 d = glm::normalize(z.direction);
  std::vector<Camera> out;
  for (int i = 0; i < z.frames; ++i) {
    double t = z.frames > 1 ? double(i) / (z.frames - 1) : 0.0;
    double dist = z.from * std::pow(z.to / z.from, t);
    Camera c;
    c.target = z.target;
    c.eye = z.target + dist * d;
    c.up = z.up;
    c.fov_y = z.fov_y;
    out.push_back(c);
  }
  return out;
}

std::vector<Camera> keyframe_path(const std::vector<CameraKey>& keys) {
  GL_CHECK(!keys.empty());
  auto cr = [](const glm::dvec3& p0, const glm::dvec3& p1, const glm::dvec3& p2, const glm::dvec3& p3,
               double t) {
    return 0.5 * (2.0 * p1 + (p2 - p0) * t + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * (t * t) +
                  (3.0 * p1 - p0 - 3.0 * p2 + p3) * (t * t * t));
  };
  int n = keys.back().frame + 1;
  size_t m = keys.size();
  std::vector<Camera> out;
  for (int f = 0; f < n; ++f) {
    if (f <= keys.front().frame || m == 1) {
      out.push_back(keys.front().cam);
      continue;
    }
    size_t i = 0;
    while (i + 1 < m && keys[i + 1].frame < f) ++i;
    if (i + 1 >= m) {
      out.push_back(keys.back().cam);
      continue;
    }
    const Camera& c1 = keys[i].cam;
    const Camera& c2 = keys[i + 1].cam;
    // Missing neighbours are reflected so the spline's ends have natural tangents.
    auto pick = [&](auto member) {
      glm::dvec3 p1 = c1.*member, p2 = c2.*member;
      glm::dvec3 p0 = i > 0 ? keys[i - 1].cam.*member : 2.0 * p1 - p2;
      glm::dvec3 p3 = i + 2 < m ? keys[i + 2].cam.*member : 2.0 * p2 - p1;
      return std::array<glm::dvec3, 4>{p0, p1, p2, p3};
    };
    double t = double(f - keys[i].frame) / double(keys[i + 1].frame - keys[i].frame);
    Camera c = c1;
    auto e = pick(&Camera::eye);
    auto g = pick(&Camera::target);
    auto u = pick(&Camera::up);
    c.eye = cr(e[0], e[1], e[2], e[3], t);
    c.target = cr(g[0], g[1], g[2], g[3], t);
    c.up = cr(u[0], u[1], u[2], u[3], t);
    if (glm::length(c.up) > 0) c.up = glm::normalize(c.up);
    c.fov_y = c1.fov_y + (c2.fov_y - c1.fov_y) * t;
    c.height = c1.height + (c2.height - c1.height) * t;
    out.push_back(c);
  }
  return out;
}

TransferFunction blend_tf(const TransferFunction& a, const TransferFunction& b, double w,
                          const std::array<double, 2>& dataset_range) {
  if (w <= 0) return a;
  if (w >= 1) return b;
  TransferFunction t;
  auto ra = a.effective_range(dataset_range), rb = b.effective_range(dataset_range);
  t.range = std::array<double, 2>{ra[0] + (rb[0] - ra[0]) * w, ra[1] + (rb[1] - ra[1]) * w};
  std::set<double> cs, os;
  for (auto& p : a.colors) cs.insert(p[0]);
  for (auto& p : b.colors) cs.insert(p[0]);
  for (auto& p : a.opacity) os.insert(p[0]);
  for (auto& p : b.opacity) os.insert(p[0]);
  for (double s : cs) {
    auto ca = a.color_at(s), cb = b.color_at(s);
    t.colors.push_back({s, ca[0] + (cb[0] - ca[0]) * w, ca[1] + (cb[1] - ca[1]) * w, ca[2] + (cb[2] - ca[2]) * w});
  }
  for (double s : os) t.opacity.push_back({s, a.opacity_at(s) + (b.opacity_at(s) - a.opacity_at(s)) * w});
  return t;
}

TransferFunction Job::tf_at(int frame, const std::array<double, 2>& dataset_range) const {
  if (tf_keys.empty()) return default_tf();
  if (frame <= tf_keys.front().first || tf_keys.size() == 1) return tf_keys.front().second;
  for (size_t i = 0; i + 1 < tf_keys.size(); ++i) {
    auto& [f0, t0] = tf_keys[i];
    auto& [f1, t1] = tf_keys[i + 1];
    if (frame == f1) return t1;
    if (frame >= f0 && frame < f1) return blend_tf(t0, t1, double(frame - f0) / (f1 - f0), dataset_range);
  }
  return tf_keys.back().second;
}

std::string Job::frame_name(int i) const {
  char buf[64];
  std::snprintf(buf, sizeof buf, "frame_%05d.%s", i, format == ImageFormat::Exr ? "exr" : "png");
  return buf;
}

Job parse_job(const nlohmann::json& j, const std::string& where, const std::string& base_dir) {
  validate_job_schema(j, where);
  Job job;
  job.spec = j;
  {
    std::string canon = j.dump();  // nlohmann sorts object keys: a canonical form
    uint64_t h = 1469598103934665603ull;
    for (unsigned char c : canon) h = (h ^ c) * 1099511628211ull;
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    job.digest = buf;
  }
  job.dataset = j["dataset"].get<std::string>();
  // Only a plain path is relative to the job file; procedural specs and URLs are taken as they are.
  if (job.dataset.rfind("procedural:", 0) != 0 && job.dataset.find("://") == std::string::npos) {
    std::filesystem::path p(job.dataset);
    if (p.is_relative() && !base_dir.empty()) job.dataset = (std::filesystem::path(base_dir) / p).string();
  }
  job.width = j["width"];
  job.height = j["height"];
  job.format = get_or<std::string>(j, "format", "exr") == "png" ? ImageFormat::Png : ImageFormat::Exr;
  if (j.contains("layers"))
    job.layers = j["layers"].get<std::vector<std::string>>();
  else
    job.layers = {"depth", "lod", "classification"};
  if (j.contains("background"))
    for (int c = 0; c < 3; ++c) job.background[c] = j["background"][c].get<float>();

  FrameParams& p = job.params;
  p.width = job.width;
  p.height = job.height;
  RendererConfig& cfg = job.config;
  if (j.contains("options")) {
    const auto& o = j["options"];
    RenderSpec spec;
    spec.frame = p;
    apply_render_json(o, spec, where + ": options");
    p = spec.frame;
    if (o.contains("strategy")) p.strategy = o["strategy"] == "global" ? Strategy::Global : Strategy::Greedy;
    if (o.contains("engine")) cfg.engine = o["engine"] == "reference" ? Engine::Reference : Engine::Vulkan;
    cfg.brick = get_or(o, "brick", cfg.brick);
    cfg.pool_mb = get_or<uint64_t>(o, "pool_mb", cfg.pool_mb);
    cfg.hash_size = get_or<uint32_t>(o, "hash_size", cfg.hash_size);
    cfg.threads = get_or(o, "threads", cfg.threads);
    cfg.device = get_or(o, "device", cfg.device);
    job.cache_mb = get_or<uint64_t>(o, "cache_mb", job.cache_mb);
  }
  // A cold Vulkan renderer's frame starts with a 1/8-size preview pass that asks for its bricks
  // at a fraction of a full-size pass's cost (the converged image does not depend on it); the
  // runner drops it once the renderer is warm.
  p.preview = cfg.engine == Engine::Vulkan ? kColdPreview : 0;
  // Only an EXR carries the depth, lod and class layers: a PNG job's passes do not store them.
  p.layers = job.format == ImageFormat::Exr;
  p.progressive = false;  // a batch keeps converged frames only
  cfg.final_only_frames = true;
  // A converged frame is the same from a cold or a warm renderer (docs/rendering.md): one for all.
  job.reuse_renderer = true;
  if (j.contains("options") && j["options"].contains("reuse_renderer"))
    job.reuse_renderer = j["options"]["reuse_renderer"].get<bool>();

  if (j.contains("tf") && j.contains("tf_keyframes"))
    throw UsageError(where + ": tf_keyframes: give either tf or tf_keyframes, not both");
  if (j.contains("tf")) job.tf_keys.push_back({0, tf_from_json(j["tf"], where + ": tf")});
  if (j.contains("tf_keyframes")) {
    const auto& ks = j["tf_keyframes"];
    for (size_t i = 0; i < ks.size(); ++i) {
      std::string w = where + ": tf_keyframes[" + std::to_string(i) + "]";
      int f = ks[i]["frame"];
      if (!job.tf_keys.empty() && f <= job.tf_keys.back().first)
        throw UsageError(w + ".frame: frames must increase from one key to the next");
      job.tf_keys.push_back({f, tf_from_json(ks[i]["tf"], w + ".tf")});
    }
  }

  const auto& cp = j["camera_path"];
  if (cp.contains("orbit")) {
    const auto& o = cp["orbit"];
    Orbit orb;
    orb.frames = o["frames"];
    if (o.contains("axis")) orb.axis = vec3(o["axis"]);
    if (glm::length(orb.axis) == 0) throw UsageError(where + ": camera_path.orbit.axis: must not be zero");
    if (o.contains("target")) orb.target = vec3(o["target"]);
    orb.elevation = get_or(o, "elevation", orb.elevation);
    orb.start = get_or(o, "start", orb.start);
    orb.degrees = get_or(o, "degrees", orb.degrees);
    orb.distance = get_or(o, "distance", orb.distance);
    orb.fov_y = get_or(o, "fov_y", orb.fov_y);
    orb.height = get_or(o, "height", orb.height);
    if (get_or<std::string>(o, "projection", "perspective") == "orthographic") orb.projection = Projection::Orthographic;
    job.cameras = orbit_path(orb);
  } else if (cp.contains("zoom")) {
    const auto& o = cp["zoom"];
    Zoom z;
    z.frames = o["frames"];
    z.from = o["from"];
    z.to = o["to"];
    if (o.contains("direction")) z.direction = vec3(o["direction"]);
    if (glm::length(z.direction) == 0) throw UsageError(where + ": camera_path.zoom.direction: must not be zero");
    if (o.contains("target")) z.target = vec3(o["target"]);
    if (o.contains("up")) z.up = vec3(o["up"]);
    z.fov_y = get_or(o, "fov_y", z.fov_y);
    job.cameras = zoom_path(z);
  } else {
    const auto& ks = cp["keyframes"];
    std::vector<CameraKey> keys;
    for (size_t i = 0; i < ks.size(); ++i) {
      std::string w = where + ": camera_path.keyframes[" + std::to_string(i) + "]";
      nlohmann::json cj = ks[i];
      int f = cj["frame"];
      cj.erase("frame");
      if (!keys.empty() && f <= keys.back().frame)
        throw UsageError(w + ".frame: frames must increase from one key to the next");
      keys.push_back({f, camera_from_json(cj, w)});
    }
    job.cameras = keyframe_path(keys);
  }
  for (size_t i = 0; i < job.cameras.size(); ++i)
    validate_camera(job.cameras[i], where + ": camera_path, frame " + std::to_string(i));
  return job;
}

Job load_job(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw UsageError(path + ": cannot open the job file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range for 1e999
    throw UsageError(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  std::string base = std::filesystem::path(path).parent_path().string();
  return parse_job(j, path, base);
}

}  // namespace gridleap::batch
