// Text messages of a stream (proto/schemas/*.schema.json, client side): the checks of the
// server's message handler (a JSON object with a string type of the client's kinds, then its
// schema), then every field the handler reads, read as the type it reads it as, and the camera
// and TF parsed as the handler parses them. The schema is what stands between a client and
// those reads, so a document it admits must never make them throw anything but UsageError.
#include <algorithm>
#include <cmath>

#include "core/camera.h"
#include "core/tf.h"
#include "json_harness.h"
#include "net/protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  static const net::Schemas schemas;
  static const char* const kClientTypes[] = {"hello", "open", "camera", "tf", "viewport", "options", "ack"};
  return fuzz::fuzz_json(data, n, [](const nlohmann::json& j) {
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) return;
    std::string type = j["type"];
    if (std::find(std::begin(kClientTypes), std::end(kClientTypes), type) == std::end(kClientTypes)) return;
    schemas.validate(type, j, type);
    (void)j.value("id", uint32_t(0));
    if (type == "hello") {
      (void)j.at("protocol").get<int>();
      if (j.contains("token")) (void)j["token"].get<std::string>();
    } else if (type == "ack") {
      (void)j.at("seq").get<uint64_t>();
    } else if (type == "open") {
      (void)j.at("dataset").get<std::string>();
    } else if (type == "camera") {
      validate_camera(camera_from_json(j.at("camera"), "camera"));
      (void)j.value("moving", true);
    } else if (type == "tf") {
      tf_from_json(j.at("tf"), "tf");
      (void)j.value("moving", false);
    } else if (type == "viewport") {
      double dpr = j.value("dpr", 1.0);
      (void)std::lround(j.at("width").get<int>() * dpr);
      (void)std::lround(j.at("height").get<int>() * dpr);
    } else if (type == "options") {
      (void)j.value("shading", false);
      if (j.contains("quality")) {
        (void)j["quality"].value("moving", 0);
        (void)j["quality"].value("still", 0);
      }
      if (j.contains("still_format")) (void)(j["still_format"] == "png");
      (void)j.value("moving_scale", 0.0);
      (void)j.value("moving_passes", 0);
      (void)j.value("settle_ms", 0);
      (void)j.value("preview", 0);
    }
  });
}
