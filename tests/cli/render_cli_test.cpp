// `gridleap render` end to end with the reference engine on a procedural source: every output
// format, the stats file, and clean one-line failures on bad files and options.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_test_util.h"

namespace fs = std::filesystem;

namespace {

using gltest::Result;
using gltest::run;
using gltest::slurp;

void spit(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

uint32_t be32(const std::vector<uint8_t>& b, size_t at) {
  return uint32_t(b[at]) << 24 | uint32_t(b[at + 1]) << 16 | uint32_t(b[at + 2]) << 8 | b[at + 3];
}

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("gridleap_render_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }
  std::string base(const std::string& size = "20x14") const {
    return "render 'procedural:marschner-lobb?size=24' --engine reference --size " + size + " ";
  }
  fs::path dir;
};

}  // namespace

TEST_F(RenderCli, WritesPngJpegAndExrAndStats) {
  fs::path cam = dir / "cam.json", tf = dir / "tf.json";
  spit(cam, R"({"eye": [1.5, 1.2, 1.0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y": 35})");
  spit(tf, R"({"colors": [[0, 1, 0.5, 0], [1, 0, 0.5, 1]], "opacity": [[0, 0], [1, 0.5]]})");
  Result r = run(base() + "-o " + (dir / "a.png").string() + " --camera " + cam.string() +
                 " --tf " + tf.string() + " --shading --stats " + (dir / "s.json").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  auto png = slurp(dir / "a.png");
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png[1], 'P');
  EXPECT_EQ(be32(png, 16), 20u);  // IHDR width
  EXPECT_EQ(be32(png, 20), 14u);  // IHDR height

  std::ifstream sf(dir / "s.json");
  auto stats = nlohmann::json::parse(sf);
  EXPECT_EQ(stats["converged"], true);
  EXPECT_EQ(stats["passes"], 1);
  EXPECT_GT(stats["total"]["samples"].get<uint64_t>(), 0u);
  EXPECT_EQ(stats["total"]["rays_finished"], 20 * 14);

  r = run(base() + "-o " + (dir / "a.jpg").string() + " --background 1,1,1");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto jpg = slurp(dir / "a.jpg");
  ASSERT_GT(jpg.size(), 2u);
  EXPECT_EQ(jpg[0], 0xFF);
  EXPECT_EQ(jpg[1], 0xD8);

  r = run(base() + "-o " + (dir / "a.exr").string() + " --debug classification");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto exr = slurp(dir / "a.exr");
  ASSERT_GT(exr.size(), 4u);
  EXPECT_EQ(exr[0], 0x76);
  EXPECT_EQ(exr[1], 0x2f);
  std::string hdr(exr.begin(), exr.begin() + std::min<size_t>(exr.size(), 4096));
  EXPECT_NE(hdr.find("depth"), std::string::npos);
  EXPECT_NE(hdr.find("gridleap.camera"), std::string::npos);

  // Only the outputs: no temporaries left in the folder.
  int files = 0;
  for (auto& e : fs::directory_iterator(dir)) ++files, (void)e;
  EXPECT_EQ(files, 6);
}

TEST_F(RenderCli, AcceptsAParaViewPresetAndAnOrthographicCamera) {
  fs::path cam = dir / "ortho.json", tf = dir / "preset.json";
  spit(cam, R"({"eye": [0, 0, 3], "up": [0, 1, 0], "projection": "orthographic", "height": 1.2})");
  spit(tf, R"([{"Name": "test", "ColorSpace": "RGB",
                "RGBPoints": [0, 0, 0, 1, 0.5, 1, 1, 1, 1, 1, 0, 0],
                "Points": [0, 0, 0.5, 0, 1, 0.8, 0.5, 0]}])");
  fs::path out = dir / "p.png";
  Result r = run(base() + "-o " + out.string() + " --camera " + cam.string() + " --tf " +
                 tf.string() + " --stats " + (dir / "s.json").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(fs::exists(out));
  std::ifstream sf(dir / "s.json");
  EXPECT_GT(nlohmann::json::parse(sf)["total"]["samples"].get<uint64_t>(), 0u);
}

TEST_F(RenderCli, BadCameraOrTfFileIsAOneLineErrorNamingFileAndField) {
  fs::path out = dir / "x.png";
  fs::path cam = dir / "badcam.json";
  spit(cam, R"({"target": [0, 0, 0]})");
  Result r = run(base() + "-o " + out.string() + " --camera " + cam.string());
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("badcam.json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("eye"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;

  spit(cam, "{not json");
  r = run(base() + "-o " + out.string() + " --camera " + cam.string());
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("badcam.json: invalid JSON"), std::string::npos) << r.out;

  fs::path tf = dir / "badtf.json";
  spit(tf, R"({"opacity": [[0, 0], [1, 1]]})");
  r = run(base() + "-o " + out.string() + " --tf " + tf.string());
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("badtf.json.colors"), std::string::npos) << r.out;

  r = run(base() + "-o " + out.string() + " --tf " + (dir / "missing.json").string());
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("missing.json"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(RenderCli, UsageErrorsExitTwo) {
  fs::path out = dir / "x.png";
  EXPECT_EQ(run(base() + "-o " + (dir / "x.bmp").string()).rc, 2);
  EXPECT_EQ(run(base("20by10") + "-o " + out.string()).rc, 2);
  EXPECT_EQ(run(base("0x10") + "-o " + out.string()).rc, 2);
  EXPECT_EQ(run(base() + "-o " + out.string() + " --brick 48").rc, 2);
  EXPECT_EQ(run(base() + "-o " + out.string() + " --background 1,2").rc, 2);
  EXPECT_EQ(run(base() + "-o " + out.string() + " --step 0").rc, 2);
  EXPECT_EQ(run("render -o " + out.string()).rc, 2);
  EXPECT_FALSE(fs::exists(out));
}

// The mode flags reach the renderer (a MIP, an iso surface and a slice each make their own
// picture), and bad values are one line naming the render parameter, exit 2.
TEST_F(RenderCli, ModesAndSlicesAndTheirErrors) {
  std::vector<std::vector<uint8_t>> pics;
  for (std::string flags : {"", "--mode mip", "--mode iso --iso 0.4 --jitter", "--mode mip --clip=-1,0,0,0 --crop 0,0,0,1,1,0.6",
                            "--slice-origin 0,0,0 --slice-width 1"}) {
    fs::path out = dir / ("m" + std::to_string(pics.size()) + ".png");
    Result r = run(base() + "--full-res -o " + out.string() + " " + flags);
    ASSERT_EQ(r.rc, 0) << flags << ": " << r.out;
    pics.push_back(slurp(out));
    for (size_t i = 0; i + 1 < pics.size(); ++i) EXPECT_NE(pics[i], pics.back()) << flags;
  }
  fs::path out = dir / "bad.png";
  auto fails = [&](const std::string& flags, const std::string& needle) {
    Result r = run(base() + "-o " + out.string() + " " + flags);
    EXPECT_EQ(r.rc, 2) << flags << ": " << r.out;
    EXPECT_NE(r.out.find(needle), std::string::npos) << flags << ": " << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  };
  fails("--mode iso --iso abc", "iso: not a number");
  fails("--mode iso", "iso: required by mode iso");
  fails("--clip 0,0,0,1", "clip[0].normal: must not be zero");
  std::string seven;
  for (int i = 0; i < 7; ++i) seven += " --clip 1,0,0,0.5";
  fails(seven, "clip: 7 planes, at most 6");
  fails("--crop 0.5,0,0,0.4,1,1", "crop: u0x");
  fails("--slice-origin 0,0,0 --slice-up 1,1,0 --slice-width 1", "slice: right and up must be orthonormal");
  fails("--step 0", "step: must be a positive number");
  EXPECT_FALSE(fs::exists(out));
}

// `bench paper --datasets/--render-bricks` narrow Table 1 to the rows asked for (how a long
// full-size run is split across processes).
TEST_F(RenderCli, BenchPaperTable1TakesDatasetsAndBricks) {
  fs::path out = dir / "paper";
  Result r = run("bench paper --engine reference --size 16x12 --frames 2 --only table1 --out " + out.string() +
                 " --datasets 'procedural:marschner-lobb?size=16' --render-bricks 16");
  ASSERT_EQ(r.rc, 0) << r.out;
  std::ifstream f(out / "table1.json");
  auto j = nlohmann::json::parse(f);
  ASSERT_EQ(j["rows"].size(), 1u) << j.dump();
  EXPECT_EQ(j["rows"][0]["dataset"], "procedural:marschner-lobb?size=16");
  EXPECT_EQ(j["rows"][0]["brick"], 16);
  EXPECT_EQ(j["rows"][0]["summary"]["converged_frames"], 2);
  EXPECT_FALSE(fs::exists(out / "table1.partial.json"));

  r = run("bench paper --engine reference --only table1 --out " + out.string() + " --render-bricks 16,48");
  EXPECT_EQ(r.rc, 2) << r.out;
  EXPECT_NE(r.out.find("--render-bricks: 48"), std::string::npos) << r.out;
}

// `bench render --pass-psnr`: each pass's time and its PSNR against the frame's converged
// picture, and the times the peers bench compares (first full-size pass, first within 30 dB),
// on the Vulkan engine with its preview (the reference engine converges in one pass).
TEST_F(RenderCli, BenchRenderScoresEveryPass) {
  fs::path out = dir / "bench.json";
  Result r = run("bench render --source 'procedural:mandelbulb?size=64' --engine vulkan --size 64x48 --frames 2"
                 " --scenario rotation --preview 4 --pool-mb 16 --pass-psnr --per-pass -o " + out.string());
  ASSERT_EQ(r.rc, 0) << r.out;
  std::ifstream in(out);
  auto j = nlohmann::json::parse(in);
  const auto& s = j["scenarios"][0];
  for (const auto& f : s["frames"]) {
    const auto& pp = f["per_pass"];
    ASSERT_EQ(pp.size(), f["passes"].get<size_t>());
    ASSERT_GE(pp.size(), 2u) << "a preview never converges";
    EXPECT_EQ(pp.back()["psnr_vs_converged_db"], "inf");
    EXPECT_TRUE(pp[0]["psnr_vs_converged_db"].is_number()) << pp[0].dump();
    EXPECT_DOUBLE_EQ(f["first_pass_ms"].get<double>(), pp[0]["end_ms"].get<double>());
    EXPECT_DOUBLE_EQ(f["full_size_ms"].get<double>(), pp[1]["end_ms"].get<double>());
    double within = -1, last = 0;
    for (const auto& p : pp) {
      EXPECT_GE(p["end_ms"].get<double>(), last);
      last = p["end_ms"].get<double>();
      bool hit = p["psnr_vs_converged_db"] == "inf" || p["psnr_vs_converged_db"].get<double>() >= 30;
      if (within < 0 && hit) within = last;
    }
    EXPECT_DOUBLE_EQ(f["within_30db_ms"].get<double>(), within);
    EXPECT_LE(last, f["wall_ms"].get<double>());
  }
  EXPECT_DOUBLE_EQ(s["summary"]["first_within_30db_ms"].get<double>(), s["frames"][0]["within_30db_ms"].get<double>());
  EXPECT_DOUBLE_EQ(s["summary"]["first_full_size_ms"].get<double>(), s["frames"][0]["full_size_ms"].get<double>());
}

// The TF-change study measures the change against the warm unchanged frame of the same camera.
TEST_F(RenderCli, BenchPaperTfChangeHasWarmBaseline) {
  fs::path out = dir / "paper";
  Result r = run("bench paper --quick --engine reference --size 24x16 --only tf_change --out " + out.string());
  ASSERT_EQ(r.rc, 0) << r.out;
  std::ifstream f(out / "tf_change.json");
  auto j = nlohmann::json::parse(f);
  ASSERT_TRUE(j.contains("warm_unchanged")) << j.dump();
  EXPECT_TRUE(j["warm_unchanged"]["converged"].get<bool>());
  double unchanged = j["warm_unchanged"]["wall_ms"], change = j["after_change"]["wall_ms"];
  EXPECT_NEAR(j["change_over_unchanged"].get<double>(), change / unchanged, 1e-9 * change / unchanged);
  EXPECT_NE(j["tf_before"], j["tf_after"]);
}
