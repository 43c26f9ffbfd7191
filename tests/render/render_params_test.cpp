// The one parser of render parameters: every field lands where it should, and bad input is a
// UsageError naming the field (never a CLI flag).
#include "render/render_params.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace gridleap {
namespace {

using nlohmann::json;

std::string error_of(const json& j) {
  RenderSpec s;
  try {
    apply_render_json(j, s);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

TEST(RenderParams, EveryFieldLands) {
  RenderSpec s;
  apply_render_json(json::parse(R"({
    "camera": {"eye": [0, 0, 3]}, "tf": {"colors": [[0, 1, 0, 0]], "opacity": [[0, 0.5]]},
    "width": 30, "height": 20, "step": 0.25, "ert": 0.9, "pixel_error": 2, "shading": true,
    "full_res": true, "max_passes": 7, "background": [0.5, 0, 1],
    "mode": "iso", "iso": 42.5, "jitter": true,
    "clip": [{"normal": [1, 0, 0], "offset": 0.1}, {"normal": [0, -1, 0]}],
    "crop": [0, 0.1, 0.2, 0.9, 1, 1],
    "slice": {"origin": [0, 0, 0.1], "right": [0, 1, 0], "up": [0, 0, 1], "width": 0.8}})"),
                    s);
  ASSERT_TRUE(s.camera && s.tf && s.background);
  EXPECT_EQ(s.camera->eye, glm::dvec3(0, 0, 3));
  const FrameParams& p = s.frame;
  EXPECT_EQ(p.width, 30);
  EXPECT_EQ(p.height, 20);
  EXPECT_EQ(p.step, 0.25);
  EXPECT_EQ(p.ert, 0.9);
  EXPECT_EQ(p.pixel_error, 2);
  EXPECT_TRUE(p.shading && p.full_res);
  EXPECT_EQ(p.max_passes, 7);
  EXPECT_EQ((*s.background)[2], 1.0f);
  const ModeParams& m = p.modes;
  EXPECT_EQ(m.mode, Mode::Iso);
  EXPECT_EQ(*m.iso, 42.5);
  EXPECT_TRUE(m.jitter);
  ASSERT_EQ(m.clip.size(), 2u);
  EXPECT_EQ(m.clip[0].offset, 0.1);
  EXPECT_EQ(m.clip[1].normal, glm::dvec3(0, -1, 0));
  EXPECT_EQ(m.clip[1].offset, 0.0);
  EXPECT_EQ((*m.crop)[1], 0.1);
  EXPECT_EQ(m.slice->width, 0.8);
  // The JSON form reads back as the same parameters.
  ModeParams back;
  apply_mode_json(mode_to_json(m), back);
  EXPECT_EQ(back, m);
  // Defaults: a frame as section 5 draws it.
  EXPECT_EQ(mode_to_json(ModeParams{}), json::object());
}

TEST(RenderParams, ErrorsNameTheField) {
  auto has = [](const json& j, const std::string& needle) {
    std::string e = error_of(j);
    EXPECT_NE(e.find(needle), std::string::npos) << j.dump() << " -> '" << e << "'";
    EXPECT_EQ(e.find("--"), std::string::npos) << e;
  };
  json plane = {{"normal", {0, 0, 1}}, {"offset", 0}};
  has({{"clip", json::array({plane, plane, plane, plane, plane, plane, plane})}}, "clip: 7 planes, at most 6");
  has({{"clip", {{{"normal", {0, 0, 0}}}}}}, "clip[0].normal: must not be zero");
  has({{"clip", {{{"offset", 1}}}}}, "clip[0].normal: missing");
  has({{"crop", {0, 0, 0.6, 1, 1, 0.5}}}, "crop: u0z");
  has({{"crop", {0, 0, 0}}}, "crop: expected an array of 6 numbers");
  has({{"mode", "iso"}, {"iso", "abc"}}, "iso: not a number");
  has({{"mode", "iso"}}, "iso: required by mode iso");
  has({{"mode", "xray"}}, "mode: 'xray' is not one of");
  has({{"jitter", 1}}, "jitter: not a boolean");
  has({{"slice", {{"origin", {0, 0, 0}}, {"right", {1, 0, 0}}, {"up", {1, 1, 0}}, {"width", 1}}}}, "slice: right and up must be orthonormal");
  has({{"slice", {{"origin", {0, 0, 0}}, {"right", {2, 0, 0}}, {"up", {0, 1, 0}}, {"width", 1}}}}, "slice: right and up must be orthonormal");
  has({{"slice", {{"origin", {0, 0, 0}}, {"right", {1, 0, 0}}, {"up", {0, 1, 0}}}}}, "slice.width: missing");
  has({{"step", 0}}, "step: must be a positive number");
  has({{"step", "fast"}}, "step: not a number");
  has({{"ert", 2}}, "ert: must be in (0, 1]");
  has({{"pixel_error", -1}}, "pixel_error");
  has({{"width", 0}}, "width");
  has({{"max_passes", 1.5}}, "max_passes: not an integer");
  has({{"background", {0, 0, 2}}}, "background");
  // A prefix names where the object sits (a batch job's options, a stream message).
  RenderSpec s;
  try {
    apply_render_json({{"iso", "x"}}, s, "job.json: options");
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_STREQ(e.what(), "job.json: options.iso: not a number");
  }
}

TEST(RenderParams, ValidateCatchesWhatTheRenderersGet) {
  FrameParams p;
  EXPECT_NO_THROW(validate_frame_params(p));
  p.modes.clip.resize(7);
  for (auto& c : p.modes.clip) c.normal = {1, 0, 0};
  EXPECT_THROW(validate_frame_params(p), UsageError);
  p.modes.clip.resize(2);
  p.modes.clip[1].normal = {0, 0, 0};
  try {
    validate_frame_params(p);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_STREQ(e.what(), "clip[1].normal: must not be zero");
  }
}

TEST(RenderParams, JitterIsThePcgHashOfThePixel) {
  // Values of section 10's formula computed apart (Python, arbitrary-precision integers masked
  // to 32 bits).
  EXPECT_DOUBLE_EQ(pixel_jitter(0), 0.030199944972991943);
  EXPECT_DOUBLE_EQ(pixel_jitter(1), 0.6591631174087524);
  EXPECT_DOUBLE_EQ(pixel_jitter(2), 0.4784972667694092);
  EXPECT_DOUBLE_EQ(pixel_jitter(12345), 0.9545696377754211);
  EXPECT_DOUBLE_EQ(pixel_jitter(4294967295u), 0.8990827202796936);
}

}  // namespace
}  // namespace gridleap
