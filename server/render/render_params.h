#pragma once
// The one parser of render parameters: the HTTP render body, a stream's options message, a batch
// job's options and the render CLI (which maps its flags onto the same JSON names) all become a
// RenderSpec here, and every renderer checks a FrameParams with validate_frame_params. Errors
// name the JSON field ("iso: not a number", "clip[2].normal: must not be zero"), never a flag.
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/camera.h"
#include "core/tf.h"
#include "render/frame_renderer.h"

namespace gridleap {

struct RenderSpec {
  std::optional<Camera> camera;
  std::optional<TransferFunction> tf;
  FrameParams frame;
  std::optional<std::array<float, 3>> background;
};

// Applies the fields present in the object j over spec (absent ones keep their value): camera,
// tf, width, height, step, ert, pixel_error, shading, full_res, max_passes, background, mode,
// iso, clip, crop, jitter, slice. Unknown keys are left to the caller (schemas reject them).
// `where` prefixes field names in errors ("" for none). Throws UsageError; the result passes
// validate_frame_params.
void apply_render_json(const nlohmann::json& j, RenderSpec& spec, const std::string& where = "");

// The mode fields alone (mode, iso, clip, crop, jitter, slice) over m.
void apply_mode_json(const nlohmann::json& j, ModeParams& m, const std::string& where = "");
nlohmann::json mode_to_json(const ModeParams& m);  // only what differs from the defaults

// Throws UsageError naming the parameter (width, step, ert, pixel_error, max_passes, preview,
// iso, clip[i].normal, crop, slice...).
void validate_frame_params(const FrameParams& p);
void validate_mode_params(const ModeParams& m, const std::string& where = "");

Mode parse_mode(const std::string& s, const std::string& what);

// Rendering model section 10: j of pixel index px + W py, the top 24 bits of its 32-bit PCG
// hash as a fraction of a step (the shader's pixel_jitter computes the same in 32-bit floats).
double pixel_jitter(uint32_t index);

}  // namespace gridleap
