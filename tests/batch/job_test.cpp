// Job parsing, schema errors and camera paths, checked against values computed here.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "batch/job.h"
#include "core/error.h"

using namespace gridleap;
using namespace gridleap::batch;
using nlohmann::json;

namespace {

json base_job() {
  return json::parse(R"({"dataset": "procedural:marschner-lobb?size=64", "width": 96, "height": 72,
    "format": "exr", "camera_path": {"orbit": {"frames": 6, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}}})");
}

std::string error_of(const json& j) {
  try {
    parse_job(j, "job.json", "");
  } catch (const UsageError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(BatchJob, ParsesTheIssueExample) {
  Job job = parse_job(base_job(), "job.json", "");
  EXPECT_EQ(job.frames(), 6);
  EXPECT_EQ(job.width, 96);
  EXPECT_EQ(job.format, ImageFormat::Exr);
  EXPECT_EQ(job.frame_name(3), "frame_00003.exr");
  EXPECT_EQ(job.layers.size(), 3u);
  EXPECT_EQ(job.params.width, 96);
  EXPECT_EQ(job.params.height, 72);
}

TEST(BatchJob, SchemaViolationsNameTheField) {
  json j = base_job();
  j["camera_path"]["orbit"]["frames"] = 0;
  EXPECT_NE(error_of(j).find("job.json: camera_path.orbit.frames:"), std::string::npos) << error_of(j);

  j = base_job();
  j["width"] = "wide";
  EXPECT_NE(error_of(j).find("job.json: width:"), std::string::npos) << error_of(j);

  j = base_job();
  j["options"] = {{"engine", "cuda"}};
  EXPECT_NE(error_of(j).find("job.json: options.engine:"), std::string::npos) << error_of(j);

  j = base_job();
  j["options"] = {{"brick", 48}};
  EXPECT_NE(error_of(j).find("options.brick"), std::string::npos) << error_of(j);

  j = base_job();
  j["camera_path"]["orbit"]["axis"] = {0, 1};
  EXPECT_NE(error_of(j).find("camera_path.orbit.axis"), std::string::npos) << error_of(j);

  j = base_job();
  j["tf_keyframes"] = json::array({{{"frame", 0}, {"tf", json::object()}}, {{"frame", -3}, {"tf", json::object()}}});
  EXPECT_NE(error_of(j).find("tf_keyframes[1].frame"), std::string::npos) << error_of(j);

  j = base_job();
  j.erase("dataset");
  std::string e = error_of(j);
  EXPECT_NE(e.find("job.json: "), std::string::npos) << e;
  EXPECT_NE(e.find("dataset"), std::string::npos) << e;

  j = base_job();
  j["camera_path"] = {{"orbit", {{"frames", 2}}}, {"zoom", {{"from", 3}, {"to", 1}, {"frames", 2}}}};
  EXPECT_NE(error_of(j).find("camera_path"), std::string::npos) << error_of(j);

  j = base_job();
  j["colour"] = "red";
  EXPECT_NE(error_of(j).find("colour"), std::string::npos) << error_of(j);

  // Past the schema: semantic checks keep naming the field.
  j = base_job();
  j["camera_path"] = json::parse(R"({"keyframes": [{"frame": 3, "eye": [0,0,2], "target": [0,0,0]},
                                                    {"frame": 3, "eye": [0,2,0], "target": [0,0,0]}]})");
  EXPECT_NE(error_of(j).find("camera_path.keyframes[1].frame"), std::string::npos) << error_of(j);
}

TEST(BatchJob, OrbitKeepsDistanceElevationAndEvenSteps) {
  Orbit o;
  o.frames = 8;
  o.axis = {0, 0, 1};
  o.elevation = 20;
  o.distance = 2.2;
  auto cams = orbit_path(o);
  ASSERT_EQ(cams.size(), 8u);
  const double pi = std::acos(-1.0);
  for (size_t i = 0; i < cams.size(); ++i) {
    glm::dvec3 d = cams[i].eye - cams[i].target;
    EXPECT_NEAR(glm::length(d), 2.2, 1e-12);
    EXPECT_NEAR(std::asin(d.z / glm::length(d)) * 180 / pi, 20, 1e-9);
    double az = std::atan2(d.y, d.x), az_next = std::atan2((cams[(i + 1) % 8].eye).y, (cams[(i + 1) % 8].eye).x);
    double step = std::remainder(az_next - az, 2 * pi);
    EXPECT_NEAR(std::abs(step), 2 * pi / 8, 1e-9);
  }
  // Frame 0 looks from the front (-y), as the default camera does.
  EXPECT_LT(cams[0].eye.y, -2.0);
}

TEST(BatchJob, ZoomStepsGeometrically) {
  Zoom z;
  z.frames = 5;
  z.from = 4;
  z.to = 0.25;
  auto cams = zoom_path(z);
  ASSERT_EQ(cams.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(glm::length(cams[i].eye - cams[i].target), 4.0 / std::pow(2.0, i), 1e-12);
}

TEST(BatchJob, KeyframesPassThroughKeysAndStaySmooth) {
  std::vector<CameraKey> keys;
  glm::dvec3 eyes[3] = {{0, -2, 0}, {2, 0, 0.5}, {0, 2, 1}};
  int frames[3] = {0, 10, 30};
  for (int i = 0; i < 3; ++i) {
    Camera c;
    c.eye = eyes[i];
    c.up = {0, 0, 1};
    c.fov_y = 20 + 10 * i;
    keys.push_back({frames[i], c});
  }
  auto cams = keyframe_path(keys);
  ASSERT_EQ(cams.size(), 31u);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(glm::length(cams[frames[i]].eye - eyes[i]), 0, 1e-12);
  EXPECT_NEAR(cams[20].fov_y, 35, 1e-12);
  // Uniform Catmull-Rom at the middle of the first segment, written out by hand:
  // p0 = 2*p1 - p2 (reflected), p(0.5) = (-p0 + 9 p1 + 9 p2 - p3) / 16.
  glm::dvec3 p1 = eyes[0], p2 = eyes[1], p3 = eyes[2], p0 = 2.0 * p1 - p2;
  glm::dvec3 mid = (-p0 + 9.0 * p1 + 9.0 * p2 - p3) / 16.0;
  EXPECT_NEAR(glm::length(cams[5].eye - mid), 0, 1e-12);
  // No jumps: consecutive eyes stay close.
  for (int i = 1; i < 31; ++i) EXPECT_LT(glm::length(cams[i].eye - cams[i - 1].eye), 0.5);
}

TEST(BatchJob, TfKeyframesBlendLinearly) {
  json j = base_job();
  j["tf_keyframes"] = json::parse(R"([
    {"frame": 0, "tf": {"range": [0, 1], "colors": [[0, 0, 0, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [1, 0.2]]}},
    {"frame": 4, "tf": {"range": [0, 3], "colors": [[0, 1, 0, 0], [1, 1, 0, 0]], "opacity": [[0, 0.4], [1, 0.4]]}}])");
  Job job = parse_job(j, "job.json", "");
  TransferFunction t = job.tf_at(1, {0, 1});
  ASSERT_TRUE(t.range.has_value());
  EXPECT_NEAR((*t.range)[1], 1.5, 1e-12);
  EXPECT_NEAR(t.opacity_at(1.0), 0.2 * 0.75 + 0.4 * 0.25, 1e-12);
  EXPECT_NEAR(t.opacity_at(0.0), 0.1, 1e-12);
  EXPECT_NEAR(t.color_at(0.5)[0], 0.5 * 0.75 + 1.0 * 0.25, 1e-12);
  EXPECT_EQ(tf_digest(job.tf_at(4, {0, 1})), tf_digest(job.tf_at(9, {0, 1})));
}

TEST(BatchJob, RelativeStorePathsFollowTheJobFileUrlsDoNot) {
  json j = base_job();
  j["dataset"] = "stores/head.glstore";
  EXPECT_EQ(parse_job(j, "job.json", "/data/jobs").dataset, "/data/jobs/stores/head.glstore");
  EXPECT_EQ(parse_job(base_job(), "job.json", "/data/jobs").dataset, "procedural:marschner-lobb?size=64");
  for (const char* url : {"http://h:8080/a/head.glstore", "s3://lab/head.ome.zarr?c=1", "file:///d/head.glstore"}) {
    j["dataset"] = url;
    EXPECT_EQ(parse_job(j, "job.json", "/data/jobs").dataset, url);
  }
}

TEST(BatchJob, NumbersBeyondDoubleAreAUsageErrorNamingTheFile) {
  // nlohmann's parser reports 1e999 as out_of_range, not parse_error (found by fuzz_batch_job).
  std::string path = (std::filesystem::temp_directory_path() / ("gridleap-job-" + std::to_string(getpid()) + ".json")).string();
  {
    std::ofstream f(path);
    f << R"({"dataset": "procedural:marschner-lobb?size=8", "width": 1e999, "height": 8})";
  }
  try {
    load_job(path);
    ADD_FAILURE() << "no error";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not valid JSON"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

// The modes (rendering model sections 8-11) go through the one parser of render parameters:
// they land in the frame parameters, and their errors name the job's field.
TEST(BatchJob, ModesInOptions) {
  json j = base_job();
  j["options"]["mode"] = "iso";
  j["options"]["iso"] = 0.25;
  j["options"]["jitter"] = true;
  j["options"]["clip"] = {{{"normal", {0, 0, 1}}, {"offset", 0.1}}};
  j["options"]["crop"] = {0, 0, 0, 1, 1, 0.5};
  Job job = parse_job(j, "job.json", "");
  EXPECT_EQ(job.params.modes.mode, gridleap::Mode::Iso);
  EXPECT_EQ(*job.params.modes.iso, 0.25);
  EXPECT_TRUE(job.params.modes.jitter);
  ASSERT_EQ(job.params.modes.clip.size(), 1u);
  EXPECT_EQ((*job.params.modes.crop)[5], 0.5);
  j["options"]["clip"] = {{{"normal", {0, 0, 0}}}};
  EXPECT_NE(error_of(j).find("options.clip[0].normal: must not be zero"), std::string::npos) << error_of(j);
  j["options"].erase("clip");
  j["options"]["crop"] = {0.5, 0, 0, 0.4, 1, 1};
  EXPECT_NE(error_of(j).find("options.crop: u0x"), std::string::npos) << error_of(j);
  j["options"].erase("crop");
  j["options"]["iso"] = "x";
  EXPECT_NE(error_of(j).find("iso"), std::string::npos) << error_of(j);
}
