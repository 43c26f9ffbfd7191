#include "core/camera.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace gridleap {
namespace {

glm::dvec3 vec3_field(const nlohmann::json& j, const char* key, const std::string& where,
                      bool required, glm::dvec3 def) {
  if (!j.contains(key)) {
    if (required) throw UsageError(where + "." + key + ": missing");
    return def;
  }
  const auto& v = j[key];
  if (!v.is_array() || v.size() != 3)
    throw UsageError(where + "." + key + ": expected an array of 3 numbers");
  glm::dvec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) throw UsageError(where + "." + key + ": expected an array of 3 numbers");
    out[i] = v[i].get<double>();
  }
  return out;
}

bool finite3(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace

void validate_camera(const Camera& c, const std::string& where) {
  if (!finite3(c.eye) || !finite3(c.target) || !finite3(c.up))
    throw UsageError(where + ": eye, target and up must be finite numbers");
  glm::dvec3 f = c.target - c.eye;
  double fl = glm::length(f);
  if (!(fl > 1e-12)) throw UsageError(where + ": eye and target coincide");
  double ul = glm::length(c.up);
  if (!(ul > 1e-12)) throw UsageError(where + ".up: zero vector");
  if (glm::length(glm::cross(f / fl, c.up / ul)) < 1e-9)
    throw UsageError(where + ".up: parallel to the view direction");
  if (c.projection == Projection::Perspective) {
    if (!std::isfinite(c.fov_y) || c.fov_y <= 0 || c.fov_y >= 180)
      throw UsageError(where + ".fov_y: must be in (0, 180) degrees");
  } else {
    if (!std::isfinite(c.height) || c.height <= 0)
      throw UsageError(where + ".height: must be a positive number");
  }
}

Camera camera_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw UsageError(where + ": expected a JSON object");
  Camera c;
  c.eye = vec3_field(j, "eye", where, true, c.eye);
  c.target = vec3_field(j, "target", where, false, c.target);
  c.up = vec3_field(j, "up", where, false, c.up);
  if (j.contains("projection")) {
    if (!j["projection"].is_string()) throw UsageError(where + ".projection: expected a string");
    std::string p = j["projection"];
    if (p == "perspective")
      c.projection = Projection::Perspective;
    else if (p == "orthographic")
      c.projection = Projection::Orthographic;
    else
      throw UsageError(where + ".projection: '" + p + "' is neither perspective nor orthographic");
  }
  if (j.contains("fov_y")) {
    if (!j["fov_y"].is_number()) throw UsageError(where + ".fov_y: expected a number");
    c.fov_y = j["fov_y"].get<double>();
  }
  if (j.contains("height")) {
    if (!j["height"].is_number()) throw UsageError(where + ".height: expected a number");
    c.height = j["height"].get<double>();
  } else if (c.projection == Projection::Orthographic) {
    throw UsageError(where + ".height: required for an orthographic camera");
  }
  validate_camera(c, where);
  return c;
}

nlohmann::json camera_to_json(const Camera& c) {
  nlohmann::json j;
  j["eye"] = {c.eye.x, c.eye.y, c.eye.z};
  j["target"] = {c.target.x, c.target.y, c.target.z};
  j["up"] = {c.up.x, c.up.y, c.up.z};
  if (c.projection == Projection::Perspective) {
    j["projection"] = "perspective";
    j["fov_y"] = c.fov_y;
  } else {
    j["projection"] = "orthographic";
    j["height"] = c.height;
  }
  return j;
}

Camera default_camera() {
  // The box's largest side is 1; at 30 degrees a distance of 2.2 frames its diagonal.
  Camera c;
  c.eye = glm::dvec3(0.9, -1.8, 0.9);
  c.target = glm::dvec3(0, 0, 0);
  c.up = glm::dvec3(0, 0, 1);
  c.fov_y = 30;
  return c;
}

CameraFrame camera_frame(const Camera& c) {
  CameraFrame fr;
  fr.f = glm::normalize(c.target - c.eye);
  fr.r = glm::normalize(glm::cross(fr.f, c.up));
  fr.u = glm::cross(fr.r, fr.f);
  fr.tan_half = std::tan(c.fov_y * M_PI / 360.0);
  return fr;
}

Ray camera_ray(const Camera& c, const CameraFrame& fr, int px, int py, int W, int H) {
  double a = double(W) / double(H);
  double sx = 2.0 * (px + 0.5) / W - 1.0;
  double sy = 1.0 - 2.0 * (py + 0.5) / H;
  Ray ray;
  if (c.projection == Projection::Perspective) {
    double x = sx * a * fr.tan_half;
    double y = sy * fr.tan_half;
    ray.origin = c.eye;
    ray.dir = glm::normalize(fr.f + x * fr.r + y * fr.u);
  } else {
    double x = sx * a * c.height / 2;
    double y = sy * c.height / 2;
    ray.origin = c.eye + x * fr.r + y * fr.u;
    ray.dir = fr.f;
  }
  return ray;
}

}  // namespace gridleap
