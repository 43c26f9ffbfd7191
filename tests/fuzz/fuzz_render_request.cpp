// The body of POST /api/v1/render (proto/schemas/render-request.schema.json): the schema, then
// the one parser of render parameters the server's render handler goes through.
#include "core/camera.h"
#include "core/tf.h"
#include "image/encode.h"
#include "json_harness.h"
#include "net/protocol.h"
#include "render/render_params.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  static const net::Schemas schemas;
  return fuzz::fuzz_json(data, n, [](const nlohmann::json& body) {
    schemas.validate("render-request", body, "request body");
    (void)body.at("dataset").get<std::string>();
    RenderSpec spec;
    apply_render_json(body, spec);
    if (spec.camera) validate_camera(*spec.camera);
    parse_image_format(body.value("format", std::string("png")));
    (void)body.value("quality", 90);
  });
}
