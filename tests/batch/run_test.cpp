// gridleap batch end to end: kill/resume and sharding give byte-identical frames; EXR layers of a
// scene with known answers (a constant-opacity slab seen orthographically) read back with OpenEXR.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfStringAttribute.h>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include "batch/job.h"
#include "batch/runner.h"
#include "core/error.h"
#include "core/levels.h"
#include "image/encode.h"
#include "image_compare.h"
#include "test_paths.h"

namespace fs = std::filesystem;
using namespace gridleap;
using namespace gridleap::batch;
using nlohmann::json;

namespace {

fs::path scratch(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("gridleap_batch_test_" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::vector<uint8_t> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Eight small frames of Marschner-Lobb on the reference engine: enough work per frame that a kill
// lands mid-run, little enough for a test under ASan.
fs::path write_job(const fs::path& dir) {
  json j = json::parse(R"({"dataset": "procedural:marschner-lobb?size=48", "width": 64, "height": 48,
      "format": "exr", "options": {"engine": "reference", "threads": 2},
      "tf": {"colors": [[0, 0.2, 0.4, 1], [1, 1, 0.8, 0.3]], "opacity": [[0, 0], [0.4, 0.05], [1, 0.6]]},
      "camera_path": {"orbit": {"frames": 8, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}}})");
  fs::path p = dir / "job.json";
  std::ofstream(p) << j.dump(1);
  return p;
}

pid_t spawn(const std::vector<std::string>& args) {
  pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    int devnull = ::open("/dev/null", O_WRONLY);
    dup2(devnull, STDOUT_FILENO);
    execv(gridleap::test::gridleap_bin(), argv.data());
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid) {
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

int run_batch_bin(const fs::path& job, const fs::path& out, std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {gridleap::test::gridleap_bin(), "batch", job.string(), "-o", out.string()};
  args.insert(args.end(), extra.begin(), extra.end());
  return wait_exit(spawn(args));
}

size_t frames_in_manifest(const fs::path& out) {
  std::ifstream in(out / "manifest.json");
  if (!in) return 0;
  try {
    return json::parse(in)["frames"].size();
  } catch (...) {
    return 0;  // never torn (rename), but it may not exist yet
  }
}

void expect_same_frames(const fs::path& a, const fs::path& b, int n) {
  for (int i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.exr", i);
    auto x = slurp(a / name), y = slurp(b / name);
    ASSERT_FALSE(x.empty()) << a / name;
    EXPECT_TRUE(x == y) << name << " differs between " << a << " and " << b;
  }
  json ma = json::parse(std::ifstream(a / "manifest.json")), mb = json::parse(std::ifstream(b / "manifest.json"));
  ASSERT_EQ(ma["frames"].size(), size_t(n));
  ASSERT_EQ(mb["frames"].size(), size_t(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(ma["frames"][i]["index"], i);
    EXPECT_EQ(ma["frames"][i]["sha256"], mb["frames"][i]["sha256"]);
    EXPECT_EQ(ma["frames"][i]["sha256"], sha256_hex(slurp(a / ma["frames"][i]["file"].get<std::string>())));
  }
}

}  // namespace

TEST(BatchRun, KillAndResumeGivesTheSameFiles) {
  fs::path dir = scratch("resume");
  fs::path job = write_job(dir);
  ASSERT_EQ(run_batch_bin(job, dir / "straight"), 0);

  // Kill once almost at once (during start-up) and once after the first frames, then resume.
  fs::path out = dir / "killed";
  pid_t pid = spawn({gridleap::test::gridleap_bin(), "batch", job.string(), "-o", out.string()});
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  kill(pid, SIGKILL);
  wait_exit(pid);
  pid = spawn({gridleap::test::gridleap_bin(), "batch", job.string(), "-o", out.string(), "--resume"});
  auto t0 = std::chrono::steady_clock::now();
  while (frames_in_manifest(out) < 2 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  kill(pid, SIGKILL);
  EXPECT_EQ(wait_exit(pid), 128 + SIGKILL) << "the job finished before it could be killed";
  size_t before = frames_in_manifest(out);
  EXPECT_GE(before, 2u);
  EXPECT_LT(before, 8u);
  // A frame file that was damaged after being recorded is rendered again.
  {
    std::ofstream(out / "frame_00000.exr", std::ios::binary | std::ios::trunc) << "garbage";
  }
  // A temporary left by a killed write (whether or not the kill above left one).
  std::ofstream(out / ".frame_00005.exr.tmp.AbC123") << "partial";
  ASSERT_EQ(run_batch_bin(job, out, {"--resume"}), 0);
  expect_same_frames(dir / "straight", out, 8);
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  fs::remove_all(dir);
}

TEST(BatchRun, TwoShardsEqualOneRun) {
  fs::path dir = scratch("shards");
  fs::path job = write_job(dir);
  ASSERT_EQ(run_batch_bin(job, dir / "whole"), 0);
  // Both shards at once into one folder: the manifest lock merges their entries.
  fs::path out = dir / "sharded";
  pid_t a = spawn({gridleap::test::gridleap_bin(), "batch", job.string(), "-o", out.string(), "--shard", "0/2"});
  pid_t b = spawn({gridleap::test::gridleap_bin(), "batch", job.string(), "-o", out.string(), "--shard", "1/2"});
  ASSERT_EQ(wait_exit(a), 0);
  ASSERT_EQ(wait_exit(b), 0);
  expect_same_frames(dir / "whole", out, 8);
  fs::remove_all(dir);
}

// The Vulkan renderer's pass splits depend on what its pool holds, so batch gives every frame a
// fresh renderer by default: a frame must not depend on the frames rendered before it.
TEST(BatchRun, VulkanShardsEqualOneRun) {
  fs::path dir = scratch("vulkan");
  json j = json::parse(R"({"dataset": "procedural:mandelbulb?size=128", "width": 48, "height": 36,
      "format": "exr", "options": {"engine": "vulkan", "pool_mb": 32},
      "camera_path": {"orbit": {"frames": 4, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}}})");
  fs::path job = dir / "job.json";
  std::ofstream(job) << j.dump(1);
  if (run_batch_bin(job, dir / "whole") != 0) GTEST_SKIP() << "the Vulkan engine cannot run here";
  ASSERT_EQ(run_batch_bin(job, dir / "sharded", {"--shard", "1/2"}), 0);
  ASSERT_EQ(run_batch_bin(job, dir / "sharded", {"--shard", "0/2"}), 0);
  expect_same_frames(dir / "whole", dir / "sharded", 4);
  fs::remove_all(dir);
}

// A job that names no engine renders on the default path (the Vulkan engine, a cold frame's
// preview): each frame as the reference engine shows it. At this size the level rule picks the
// finest level, so the engines differ in arithmetic only (about 64 dB on lavapipe).
TEST(BatchRun, DefaultEngineMatchesTheReference) {
  fs::path dir = scratch("default_engine");
  json j = json::parse(R"({"dataset": "procedural:mandelbulb?size=64", "width": 80, "height": 60,
      "format": "png", "camera_path": {"orbit": {"frames": 3, "axis": [0, 1, 0], "elevation": 15, "distance": 2.4}}})");
  std::ofstream(dir / "vulkan.json") << j.dump(1);
  j["options"] = {{"engine", "reference"}, {"threads", 2}};
  std::ofstream(dir / "reference.json") << j.dump(1);
  std::string cmd = std::string(gridleap::test::gridleap_bin()) + " batch -q " + (dir / "vulkan.json").string() +
                    " -o " + (dir / "vulkan").string() + " 2>" + (dir / "err.txt").string();
  int rc = std::system(cmd.c_str());
  std::ifstream ef(dir / "err.txt");
  std::string err((std::istreambuf_iterator<char>(ef)), std::istreambuf_iterator<char>());
  if (rc != 0 && err.find("vulkan: no ") != std::string::npos) GTEST_SKIP() << "the Vulkan engine cannot run here: " << err;
  ASSERT_EQ(rc, 0) << err;
  ASSERT_EQ(run_batch_bin(dir / "reference.json", dir / "reference"), 0);
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.png", i);
    int w1 = 0, h1 = 0, w2 = 0, h2 = 0;
    auto a = decode_png_rgb8(slurp(dir / "vulkan" / name), &w1, &h1);
    auto b = decode_png_rgb8(slurp(dir / "reference" / name), &w2, &h2);
    ASSERT_EQ(w1, 80);
    ASSERT_EQ(h1, 60);
    auto p = gridleap::test::covered_psnr(a, b);
    std::printf("%s: %s\n", name, gridleap::test::describe(p).c_str());
    EXPECT_GT(p.covered, 0.05) << name;
    EXPECT_GE(p.db, 50.0) << name << ": " << gridleap::test::describe(p);
  }
  json m = json::parse(std::ifstream(dir / "vulkan" / "manifest.json"));
  EXPECT_EQ(m["frames"].size(), 3u);
  fs::remove_all(dir);
}

TEST(BatchRun, BadShardAndForeignManifestAreRefused) {
  EXPECT_THROW(parse_shard("2/2"), UsageError);
  EXPECT_THROW(parse_shard("1"), UsageError);
  EXPECT_THROW(parse_shard("a/b"), UsageError);
  Shard s = parse_shard("1/3");
  EXPECT_TRUE(s.owns(4));
  EXPECT_FALSE(s.owns(3));
  fs::path dir = scratch("foreign");
  std::ofstream(dir / "manifest.json") << R"({"job_digest": "0000", "frames": [{"index": 0, "sha256": ""}]})";
  fs::path job = write_job(dir);
  EXPECT_EQ(run_batch_bin(job, dir), 2);
  fs::remove_all(dir);
}

namespace {

// A constant field: every voxel holds the same value, so a ray's opacity has a closed form.
class ConstantSource : public BrickSource {
 public:
  ConstantSource(int64_t n, uint8_t v) : v_(v) {
    info_.dims = {n, n, n};
    info_.dtype = DType::U8;
    info_.value_range = {double(v), double(v)};
    info_.id = "constant";
    info_.spec = "test:constant";
    info_.levels = compute_levels(info_.dims, info_.spacing, 16);
    info_.compression = "procedural";
  }
  const SourceInfo& info() const override { return info_; }
  void read_brick(int, const Dims3&, int b, int g, void* out) override {
    std::memset(out, v_, size_t(b + 2 * g) * (b + 2 * g) * (b + 2 * g));
  }
  std::optional<std::array<double, 2>> brick_range(int, const Dims3&, int, int) override {
    return std::array<double, 2>{double(v_), double(v_)};
  }
  void read_box(int, const Dims3& lo, const Dims3& hi, void* out) override {
    std::memset(out, v_, size_t(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]));
  }

 private:
  SourceInfo info_;
  uint8_t v_;
};

struct ExrRead {
  int w = 0, h = 0;
  std::map<std::string, std::vector<float>> ch;
  std::map<std::string, std::string> attrs;
};

ExrRead read_exr(const std::string& path) {
  Imf::InputFile f(path.c_str());
  ExrRead r;
  Imath::Box2i dw = f.header().dataWindow();
  r.w = dw.max.x - dw.min.x + 1;
  r.h = dw.max.y - dw.min.y + 1;
  Imf::FrameBuffer fb;
  for (auto it = f.header().channels().begin(); it != f.header().channels().end(); ++it) {
    auto& v = r.ch[it.name()];
    v.resize(size_t(r.w) * r.h);
    fb.insert(it.name(), Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(v.data() - dw.min.x - dw.min.y * r.w),
                                    sizeof(float), sizeof(float) * r.w));
  }
  f.setFrameBuffer(fb);
  f.readPixels(dw.min.y, dw.max.y);
  for (auto it = f.header().begin(); it != f.header().end(); ++it)
    if (auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) r.attrs[it.name()] = s->value();
  return r;
}

// A layer may be stored as "depth" or as "depth.<channel>".
const std::vector<float>& layer(const ExrRead& r, const std::string& name) {
  for (auto& [k, v] : r.ch)
    if (k == name || k.rfind(name + ".", 0) == 0) return v;
  static const std::vector<float> none;
  ADD_FAILURE() << "no EXR channel named " << name;
  return none;
}

}  // namespace

TEST(BatchRun, ExrLayersOfAConstantSlab) {
  const int64_t n = 32;
  const double a = 0.05, step = 0.5;
  json j = json::parse(R"({"dataset": "test:constant", "width": 40, "height": 30, "format": "exr",
      "options": {"engine": "reference", "full_res": true, "step": 0.5, "threads": 2},
      "tf": {"range": [0, 200], "colors": [[0, 1, 0.5, 0.25], [1, 1, 0.5, 0.25]], "opacity": [[0, 0.05], [1, 0.05]]},
      "camera_path": {"keyframes": [{"frame": 0, "eye": [0, 0, 2], "target": [0, 0, 0], "up": [0, 1, 0],
                                     "projection": "orthographic", "height": 1.5}]}})");
  Job job = parse_job(j, "slab.json", "");
  fs::path out = scratch("slab");
  RunOptions o;
  o.out_dir = out.string();
  o.progress_bar = false;
  o.source = std::make_shared<ConstantSource>(n, 100);
  RunResult res = run_batch(job, o);
  EXPECT_EQ(res.rendered, 1);
  EXPECT_EQ(res.not_converged, 0);

  ExrRead r = read_exr((out / "frame_00000.exr").string());
  ASSERT_EQ(r.w, 40);
  ASSERT_EQ(r.h, 30);
  // Written out from the model (sections 3-5): the ray crosses the box z in [-0.5, 0.5] from
  // t0 = 1.5, delta = 1/n, spacing D = step*delta, 2n samples, alpha = 1 - (1 - a)^step.
  const double delta = 1.0 / n, D = step * delta, t0 = 1.5;
  const double alpha = 1 - std::pow(1 - a, step);
  int samples = 0;
  while (t0 + (samples + 0.5) * D < 2.5) ++samples;
  const double A = 1 - std::pow(1 - alpha, samples);
  int k_half = 0;
  while (1 - std::pow(1 - alpha, k_half + 1) < 0.5) ++k_half;
  const double depth = t0 + (k_half + 0.5) * D;

  const auto& R = layer(r, "R");
  const auto& G = layer(r, "G");
  const auto& Al = layer(r, "A");
  const auto& dep = layer(r, "depth");
  const auto& lod = layer(r, "lod");
  const auto& cls = layer(r, "classification");
  ASSERT_EQ(dep.size(), size_t(40 * 30));
  // The view is 1.5 wide x 1.5 * 40 / 30 = 2 wide: pixels whose centre is inside |x|, |y| < 0.5 hit.
  int hits = 0, misses = 0;
  for (int py = 0; py < 30; ++py)
    for (int px = 0; px < 40; ++px) {
      double x = (2 * (px + 0.5) / 40 - 1) * (40.0 / 30) * 0.75, y = (1 - 2 * (py + 0.5) / 30) * 0.75;
      size_t i = size_t(py) * 40 + px;
      if (std::abs(x) < 0.48 && std::abs(y) < 0.48) {
        ++hits;
        EXPECT_NEAR(Al[i], A, 2e-3) << px << "," << py;
        EXPECT_NEAR(R[i], 1.0 * A, 2e-3);
        EXPECT_NEAR(G[i], 0.5 * A, 2e-3);
        EXPECT_NEAR(dep[i], depth, D) << px << "," << py;
        EXPECT_NEAR(lod[i], 0, 1e-6);
        EXPECT_EQ(cls[i], 3.0f) << "dense: sampled all the way without saturating";
      } else if (std::abs(x) > 0.52 || std::abs(y) > 0.52) {
        ++misses;
        EXPECT_EQ(Al[i], 0.0f);
        EXPECT_TRUE(std::isinf(dep[i]) || dep[i] > 1e30) << "never reached 0.5: " << dep[i];
        EXPECT_EQ(cls[i], 0.0f);
      }
    }
  EXPECT_GT(hits, 100);
  EXPECT_GT(misses, 100);
  EXPECT_EQ(r.attrs["gridleap.tf_digest"], tf_digest(job.tf_at(0, {100, 100})));
  EXPECT_EQ(r.attrs["gridleap.dataset"], "test:constant");
  EXPECT_EQ(r.attrs["gridleap.version"], GRIDLEAP_VERSION);
  Camera back = camera_from_json(json::parse(r.attrs["gridleap.camera"]));
  EXPECT_EQ(back.projection, Projection::Orthographic);
  EXPECT_NEAR(back.height, 1.5, 1e-12);
  json m = read_manifest(out.string());
  ASSERT_EQ(m["frames"].size(), 1u);
  EXPECT_EQ(m["frames"][0]["sha256"], sha256_hex(slurp(out / "frame_00000.exr")));
  fs::remove_all(out);
}
