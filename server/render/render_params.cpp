#include "render/render_params.h"

#include <cmath>

#include "core/error.h"

namespace gridleap {
namespace {

std::string field(const std::string& where, const std::string& name) {
  return where.empty() ? name : where + "." + name;
}

double number(const nlohmann::json& v, const std::string& name) {
  if (!v.is_number()) throw UsageError(name + ": not a number");
  double d = v.get<double>();
  if (!std::isfinite(d)) throw UsageError(name + ": not a finite number");
  return d;
}

int integer(const nlohmann::json& v, const std::string& name) {
  if (!v.is_number_integer()) throw UsageError(name + ": not an integer");
  auto i = v.get<int64_t>();
  if (i < -(int64_t(1) << 30) || i > (int64_t(1) << 30)) throw UsageError(name + ": out of range");
  return int(i);
}

bool boolean(const nlohmann::json& v, const std::string& name) {
  if (!v.is_boolean()) throw UsageError(name + ": not a boolean");
  return v.get<bool>();
}

template <size_t N>
std::array<double, N> numbers(const nlohmann::json& v, const std::string& name) {
  if (!v.is_array() || v.size() != N) throw UsageError(name + ": expected an array of " + std::to_string(N) + " numbers");
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) out[i] = number(v[i], name + "[" + std::to_string(i) + "]");
  return out;
}

glm::dvec3 vec3_of(const nlohmann::json& v, const std::string& name) {
  auto a = numbers<3>(v, name);
  return {a[0], a[1], a[2]};
}

const nlohmann::json* member(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object()) throw UsageError((where.empty() ? std::string("render parameters") : where) + ": not an object");
  auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

ClipPlane clip_of(const nlohmann::json& v, const std::string& name) {
  if (!v.is_object()) throw UsageError(name + ": expected {\"normal\": [x, y, z], \"offset\": d}");
  ClipPlane c;
  const auto* n = member(v, "normal", name);
  if (!n) throw UsageError(name + ".normal: missing");
  c.normal = vec3_of(*n, name + ".normal");
  if (const auto* d = member(v, "offset", name)) c.offset = number(*d, name + ".offset");
  return c;
}

SlicePlane slice_of(const nlohmann::json& v, const std::string& name) {
  if (!v.is_object()) throw UsageError(name + ": expected {\"origin\", \"right\", \"up\", \"width\"}");
  SlicePlane s;
  for (const char* k : {"origin", "right", "up", "width"})
    if (!v.contains(k)) throw UsageError(name + "." + k + ": missing");
  s.origin = vec3_of(v["origin"], name + ".origin");
  s.right = vec3_of(v["right"], name + ".right");
  s.up = vec3_of(v["up"], name + ".up");
  s.width = number(v["width"], name + ".width");
  return s;
}

}  // namespace

double pixel_jitter(uint32_t x) {
  uint32_t state = x * 747796405u + 2891336453u;
  uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  uint32_t h = (word >> 22u) ^ word;
  return double(h >> 8) * (1.0 / 16777216.0);
}

const char* mode_name(Mode m) {
  switch (m) {
    case Mode::Mip: return "mip";
    case Mode::Minip: return "minip";
    case Mode::Iso: return "iso";
    default: return "dvr";
  }
}

Mode parse_mode(const std::string& s, const std::string& what) {
  if (s == "dvr") return Mode::Dvr;
  if (s == "mip") return Mode::Mip;
  if (s == "minip") return Mode::Minip;
  if (s == "iso") return Mode::Iso;
  throw UsageError(what + ": '" + s + "' is not one of dvr, mip, minip, iso");
}

void apply_mode_json(const nlohmann::json& j, ModeParams& m, const std::string& where) {
  if (const auto* v = member(j, "mode", where)) {
    if (!v->is_string()) throw UsageError(field(where, "mode") + ": not a string");
    m.mode = parse_mode(v->get<std::string>(), field(where, "mode"));
  }
  if (const auto* v = member(j, "iso", where)) m.iso = number(*v, field(where, "iso"));
  if (const auto* v = member(j, "clip", where)) {
    std::string name = field(where, "clip");
    if (!v->is_array()) throw UsageError(name + ": expected an array of planes");
    if (v->size() > size_t(kMaxClipPlanes))
      throw UsageError(name + ": " + std::to_string(v->size()) + " planes, at most " + std::to_string(kMaxClipPlanes));
    m.clip.clear();
    for (size_t i = 0; i < v->size(); ++i) m.clip.push_back(clip_of((*v)[i], name + "[" + std::to_string(i) + "]"));
  }
  if (const auto* v = member(j, "crop", where)) {
    if (v->is_null())
      m.crop.reset();
    else
      m.crop = numbers<6>(*v, field(where, "crop"));
  }
  if (const auto* v = member(j, "jitter", where)) m.jitter = boolean(*v, field(where, "jitter"));
  if (const auto* v = member(j, "slice", where)) {
    if (v->is_null())
      m.slice.reset();
    else
      m.slice = slice_of(*v, field(where, "slice"));
  }
  validate_mode_params(m, where);
}

nlohmann::json mode_to_json(const ModeParams& m) {
  auto v3 = [](const glm::dvec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
  nlohmann::json j = nlohmann::json::object();
  if (m.mode != Mode::Dvr) j["mode"] = mode_name(m.mode);
  if (m.iso) j["iso"] = *m.iso;
  if (!m.clip.empty()) {
    j["clip"] = nlohmann::json::array();
    for (const auto& c : m.clip) j["clip"].push_back({{"normal", v3(c.normal)}, {"offset", c.offset}});
  }
  if (m.crop) j["crop"] = *m.crop;
  if (m.jitter) j["jitter"] = true;
  if (m.slice)
    j["slice"] = {{"origin", v3(m.slice->origin)}, {"right", v3(m.slice->right)}, {"up", v3(m.slice->up)},
                  {"width", m.slice->width}};
  return j;
}

void validate_mode_params(const ModeParams& m, const std::string& where) {
  if (m.mode == Mode::Iso && !m.iso) throw UsageError(field(where, "iso") + ": required by mode iso");
  if (m.iso && !std::isfinite(*m.iso)) throw UsageError(field(where, "iso") + ": not a finite number");
  if (m.clip.size() > size_t(kMaxClipPlanes))
    throw UsageError(field(where, "clip") + ": " + std::to_string(m.clip.size()) + " planes, at most " +
                     std::to_string(kMaxClipPlanes));
  for (size_t i = 0; i < m.clip.size(); ++i) {
    std::string name = field(where, "clip") + "[" + std::to_string(i) + "]";
    const auto& c = m.clip[i];
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(c.normal[a])) throw UsageError(name + ".normal: not finite");
    if (!std::isfinite(c.offset)) throw UsageError(name + ".offset: not finite");
    if (glm::length(c.normal) < 1e-12) throw UsageError(name + ".normal: must not be zero");
  }
  if (m.crop) {
    const auto& c = *m.crop;
    static const char* axis[3] = {"x", "y", "z"};
    for (int a = 0; a < 6; ++a)
      if (!std::isfinite(c[a])) throw UsageError(field(where, "crop") + ": not finite");
    for (int a = 0; a < 3; ++a)
      if (c[a] > c[a + 3])
        throw UsageError(field(where, "crop") + ": u0" + axis[a] + " " + std::to_string(c[a]) + " exceeds u1" + axis[a] +
                         " " + std::to_string(c[a + 3]));
  }
  if (m.slice) {
    const auto& s = *m.slice;
    std::string name = field(where, "slice");
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(s.origin[a]) || !std::isfinite(s.right[a]) || !std::isfinite(s.up[a]))
        throw UsageError(name + ": not finite");
    if (!(s.width > 0) || !std::isfinite(s.width)) throw UsageError(name + ".width: must be a positive number");
    // Orthonormal to float precision: clients send unit vectors through JSON.
    const double tol = 1e-5;
    if (std::abs(glm::length(s.right) - 1) > tol || std::abs(glm::length(s.up) - 1) > tol ||
        std::abs(glm::dot(s.right, s.up)) > tol)
      throw UsageError(name + ": right and up must be orthonormal (unit length, perpendicular)");
  }
}

void validate_frame_params(const FrameParams& p) {
  if (p.width < 1 || p.height < 1 || p.width > 16384 || p.height > 16384)
    throw UsageError("width, height: " + std::to_string(p.width) + "x" + std::to_string(p.height) +
                     " outside 1..16384");
  if (!std::isfinite(p.step) || p.step <= 0) throw UsageError("step: must be a positive number");
  if (!std::isfinite(p.ert) || p.ert <= 0 || p.ert > 1) throw UsageError("ert: must be in (0, 1]");
  if (!std::isfinite(p.pixel_error) || p.pixel_error <= 0) throw UsageError("pixel_error: must be a positive number");
  if (p.max_passes < 1) throw UsageError("max_passes: must be at least 1");
  if (p.preview < 0 || p.preview > 64) throw UsageError("preview: " + std::to_string(p.preview) + " is not in 0..64");
  validate_mode_params(p.modes);
}

void apply_render_json(const nlohmann::json& j, RenderSpec& spec, const std::string& where) {
  FrameParams& p = spec.frame;
  if (const auto* v = member(j, "camera", where)) spec.camera = camera_from_json(*v, field(where, "camera"));
  if (const auto* v = member(j, "tf", where)) spec.tf = tf_from_json(*v, field(where, "tf"));
  if (const auto* v = member(j, "width", where)) p.width = integer(*v, field(where, "width"));
  if (const auto* v = member(j, "height", where)) p.height = integer(*v, field(where, "height"));
  if (const auto* v = member(j, "step", where)) p.step = number(*v, field(where, "step"));
  if (const auto* v = member(j, "ert", where)) p.ert = number(*v, field(where, "ert"));
  if (const auto* v = member(j, "pixel_error", where)) p.pixel_error = number(*v, field(where, "pixel_error"));
  if (const auto* v = member(j, "shading", where)) p.shading = boolean(*v, field(where, "shading"));
  if (const auto* v = member(j, "full_res", where)) p.full_res = boolean(*v, field(where, "full_res"));
  if (const auto* v = member(j, "max_passes", where)) p.max_passes = integer(*v, field(where, "max_passes"));
  if (const auto* v = member(j, "background", where)) {
    auto b = numbers<3>(*v, field(where, "background"));
    std::array<float, 3> bg{};
    for (int c = 0; c < 3; ++c) {
      if (b[c] < 0 || b[c] > 1) throw UsageError(field(where, "background") + ": each channel must be in [0, 1]");
      bg[c] = float(b[c]);
    }
    spec.background = bg;
  }
  apply_mode_json(j, p.modes, where);
  try {
    validate_frame_params(p);
  } catch (const UsageError& e) {
    throw UsageError(where.empty() ? e.what() : where + "." + e.what());
  }
}

}  // namespace gridleap
