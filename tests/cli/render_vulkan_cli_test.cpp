// `gridleap render` on its defaults (the Vulkan engine, a cold frame's preview pass, the adaptive
// level choice) against the reference engine's picture of the same scene, on small frames. At
// these sizes the level rule picks the finest level, so the engines differ in arithmetic only
// (about 64 dB on lavapipe); 50 dB leaves room for another driver.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../store/test_formats.h"
#include "cli_test_util.h"
#include "image/encode.h"
#include "image_compare.h"

using gltest::Result;
using gltest::run;

namespace {

std::vector<uint8_t> png_rgb(const std::string& path, int* w, int* h) {
  return gridleap::decode_png_rgb8(gltest::slurp(path), w, h);
}

}  // namespace

TEST(RenderCliVulkan, DefaultsMatchTheReferenceEngine) {
  testfmt::TempDir d;
  struct Case {
    const char* spec;
    int w, h;
  } cases[] = {{"procedural:marschner-lobb?size=32", 64, 48}, {"procedural:mandelbulb?size=64", 160, 90}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.spec);
    std::string size = std::to_string(c.w) + "x" + std::to_string(c.h);
    std::string v = d / "v.png", r = d / "r.png", stats = d / "v.json";
    Result rv = run(std::string("render '") + c.spec + "' --size " + size + " -o " + v + " --stats " + stats);
    if (rv.rc != 0 && rv.out.find("vulkan: no ") != std::string::npos)
      GTEST_SKIP() << "the Vulkan engine cannot run here: " << rv.out;
    ASSERT_EQ(rv.rc, 0) << rv.out;
    Result rr = run(std::string("render '") + c.spec + "' --engine reference --size " + size + " -o " + r);
    ASSERT_EQ(rr.rc, 0) << rr.out;
    std::ifstream sf(stats);
    auto st = nlohmann::json::parse(sf);
    EXPECT_EQ(st["converged"], true);
    EXPECT_GE(st["passes"].get<int>(), 2) << "the preview pass and at least one at full size";
    int w1, h1, w2, h2;
    auto a = png_rgb(v, &w1, &h1), b = png_rgb(r, &w2, &h2);
    ASSERT_EQ(w1, c.w);
    ASSERT_EQ(h1, c.h);
    ASSERT_EQ(a.size(), b.size());
    auto p = gridleap::test::covered_psnr(a, b);
    std::printf("%s %s: %d passes, %s\n", c.spec, size.c_str(), st["passes"].get<int>(),
                gridleap::test::describe(p).c_str());
    EXPECT_GT(p.covered, 0.05) << "the volume hardly shows";
    EXPECT_GE(p.db, 50.0) << gridleap::test::describe(p);
  }
}
