#pragma once
// Cameras and rays, rendering model section 4.
#include <glm/glm.hpp>
#include <nlohmann/json_fwd.hpp>
#include <string>

namespace gridleap {

enum class Projection { Perspective, Orthographic };

struct Camera {
  glm::dvec3 eye{0, 0, 2.5};
  glm::dvec3 target{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  double fov_y = 30;   // degrees, perspective
  double height = 1;   // world height of the view, orthographic
  Projection projection = Projection::Perspective;
};

// Parses and validates (eye != target, non-zero up not parallel to the view, finite numbers,
// 0 < fov_y < 180, height > 0). Throws UsageError naming `where` and the field.
Camera camera_from_json(const nlohmann::json& j, const std::string& where = "camera");
nlohmann::json camera_to_json(const Camera& c);
void validate_camera(const Camera& c, const std::string& where = "camera");

// A view of the whole unit-ish volume box: looking along -y... from the front, slightly above.
Camera default_camera();

struct Ray {
  glm::dvec3 origin;
  glm::dvec3 dir;  // unit length
};

// The frame of a camera: f, r, u of the model.
struct CameraFrame {
  glm::dvec3 f, r, u;
  double tan_half = 0;  // tan(fov_y/2), perspective
};
CameraFrame camera_frame(const Camera& c);
// Pixel (px, py) of a W x H image, row 0 at the top (model section 4).
Ray camera_ray(const Camera& c, const CameraFrame& fr, int px, int py, int W, int H);

}  // namespace gridleap
