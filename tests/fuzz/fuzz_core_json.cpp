// TF and camera JSON as the CLI reads them from files and flags (no schema in front): the first
// byte chooses which. What parses must survive its own round trip unchanged.
#include "core/camera.h"
#include "core/tf.h"
#include "json_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  if (n < 1) return 0;
  bool camera = data[0] & 1;
  return fuzz::fuzz_json(data + 1, n - 1, [camera](const nlohmann::json& j) {
    if (camera) {
      Camera c = camera_from_json(j);
      validate_camera(c);
      GL_CHECK(camera_to_json(camera_from_json(camera_to_json(c))) == camera_to_json(c));
    } else {
      TransferFunction tf = tf_from_json(j);
      GL_CHECK(tf_digest(tf_from_json(tf_to_json(tf))) == tf_digest(tf));
    }
  });
}
