// The body of POST /api/v1/render (proto/schemas/render-request.schema.json): the schema, then
// every field the server's render handler reads, as the type it reads it as.
#include "core/camera.h"
#include "core/tf.h"
#include "image/encode.h"
#include "json_harness.h"
#include "net/protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  static const net::Schemas schemas;
  return fuzz::fuzz_json(data, n, [](const nlohmann::json& body) {
    schemas.validate("render-request", body, "request body");
    (void)body.at("dataset").get<std::string>();
    if (body.contains("camera")) validate_camera(camera_from_json(body["camera"], "camera"));
    if (body.contains("tf")) tf_from_json(body["tf"], "tf");
    (void)body.value("width", 512);
    (void)body.value("height", 512);
    (void)body.value("full_res", false);
    (void)body.value("shading", false);
    (void)body.value("step", 0.5);
    (void)body.value("ert", 0.99);
    (void)body.value("pixel_error", 1.0);
    (void)body.value("max_passes", 1000);
    parse_image_format(body.value("format", std::string("png")));
    (void)body.value("quality", 90);
    if (body.contains("background"))
      for (int i = 0; i < 3; ++i) (void)body["background"].at(i).get<float>();
  });
}
