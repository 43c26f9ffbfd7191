#pragma once
// A batch job (proto/batch-job.schema.json): what to render, and the camera and TF of every frame.
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/camera.h"
#include "core/tf.h"
#include "image/encode.h"
#include "render/frame_renderer.h"

namespace gridleap::batch {

struct Job {
  nlohmann::json spec;     // the job as given
  std::string digest;      // of the canonical spec: ties a manifest to its job
  std::string dataset;     // as given to open_source (store paths resolved against the job's folder)
  int width = 0, height = 0;
  ImageFormat format = ImageFormat::Exr;
  std::vector<std::string> layers;  // EXR layers: depth, lod, classification
  float background[3] = {0, 0, 0};
  FrameParams params;
  RendererConfig config;
  uint64_t cache_mb = 1024;
  // One renderer for all frames (see proto/batch-job.schema.json, options.reuse_renderer).
  bool reuse_renderer = false;
  std::vector<std::pair<int, TransferFunction>> tf_keys;  // sorted by frame; empty: grey ramp
  std::vector<Camera> cameras;                            // one per frame

  int frames() const { return int(cameras.size()); }
  // The TF of frame i: blended between keyframes, held past the ends. Keys without a range
  // take dataset_range, so keys with and without one blend.
  TransferFunction tf_at(int frame, const std::array<double, 2>& dataset_range) const;
  std::string frame_name(int i) const;  // frame_00000.exr
};

// Checks j against the schema; throws UsageError "WHERE: PATH: problem" naming the first bad
// field by its JSON path (e.g. camera_path.orbit.frames).
void validate_job_schema(const nlohmann::json& j, const std::string& where);

// Validates and expands. base_dir resolves relative store paths. Throws UsageError.
Job parse_job(const nlohmann::json& j, const std::string& where, const std::string& base_dir);
Job load_job(const std::string& path);

// Camera paths (angles in degrees, distances in world units).
struct Orbit {
  int frames = 1;
  glm::dvec3 axis{0, 0, 1}, target{0, 0, 0};
  double elevation = 20, start = 0, degrees = 360, distance = 2.2, fov_y = 30, height = 1;
  Projection projection = Projection::Perspective;
};
std::vector<Camera> orbit_path(const Orbit& o);

struct Zoom {
  int frames = 1;
  double from = 3, to = 0.8;  // eye-target distances; geometric steps between
  glm::dvec3 direction{0, -1, 0.35}, target{0, 0, 0}, up{0, 0, 1};
  double fov_y = 30;
};
std::vector<Camera> zoom_path(const Zoom& z);

struct CameraKey {
  int frame = 0;
  Camera cam;
};
// Frames 0 .. last key's frame; Catmull-Rom on eye, target, up; linear fov_y and height.
std::vector<Camera> keyframe_path(const std::vector<CameraKey>& keys);

// Linear blend of two TFs with explicit ranges (points at the union of both keys' s values).
TransferFunction blend_tf(const TransferFunction& a, const TransferFunction& b, double w,
                          const std::array<double, 2>& dataset_range);

}  // namespace gridleap::batch
