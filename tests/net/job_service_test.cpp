// Movie jobs over real loopback sockets: POST /api/v1/jobs, progress polling, frames.zip. The
// zip is read here by a reader of its own (central directory, stored entries), and each frame
// is compared with the reference renderer run in the test on the job's cameras.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <unistd.h>

#include <thread>

#include "batch/job.h"
#include "client.h"
#include "core/image.h"
#include "image/encode.h"
#include "render/frame_renderer.h"
#include "store/brick_source.h"

using namespace gridleap;
using namespace gridleap::test;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

uint32_t le32(const std::string& s, size_t at) {
  uint32_t v;
  std::memcpy(&v, s.data() + at, 4);
  return v;
}
uint16_t le16(const std::string& s, size_t at) {
  uint16_t v;
  std::memcpy(&v, s.data() + at, 2);
  return v;
}

// name -> bytes of every entry; fails the test on anything but a well-formed stored zip.
std::map<std::string, std::string> read_stored_zip(const std::string& z) {
  std::map<std::string, std::string> out;
  size_t eocd = z.rfind(std::string("PK\x05\x06", 4));
  EXPECT_NE(eocd, std::string::npos) << "no end of central directory";
  if (eocd == std::string::npos || eocd + 22 > z.size()) return out;
  uint16_t n = le16(z, eocd + 10);
  size_t cd = le32(z, eocd + 16);
  for (uint16_t i = 0; i < n; ++i) {
    EXPECT_EQ(le32(z, cd), 0x02014b50u);
    uint16_t method = le16(z, cd + 10);
    uint32_t csize = le32(z, cd + 20), usize = le32(z, cd + 24);
    uint16_t nlen = le16(z, cd + 28), xlen = le16(z, cd + 30), clen = le16(z, cd + 32);
    size_t local = le32(z, cd + 42);
    std::string name = z.substr(cd + 46, nlen);
    EXPECT_EQ(method, 0) << name << ": not stored";
    EXPECT_EQ(csize, usize) << name;
    EXPECT_EQ(le32(z, local), 0x04034b50u) << name;
    size_t data = local + 30 + le16(z, local + 26) + le16(z, local + 28);
    EXPECT_LE(data + csize, z.size()) << name;
    out[name] = z.substr(data, csize);
    cd += 46 + nlen + xlen + clen;
  }
  return out;
}

class JobsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("gridleap-jobs-test-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    auto cfg = test_config();
    cfg.jobs_dir = dir_.string();
    server_ = std::make_unique<net::Server>(cfg);
    server_->start();
    port_ = server_->port();
  }
  void TearDown() override {
    server_.reset();
    fs::remove_all(dir_);
  }
  HttpResult post(const json& body) { return http_request(port_, http::verb::post, "/api/v1/jobs", body.dump()); }
  json wait_done(const std::string& id) {
    for (int i = 0; i < 1200; ++i) {
      auto r = http_get(port_, "/api/v1/jobs/" + id);
      EXPECT_EQ(r.status, 200) << r.body;
      json st = r.parse();
      if (st["state"] == "done" || st["state"] == "failed") return st;
      std::this_thread::sleep_for(50ms);
    }
    ADD_FAILURE() << "job " << id << " never finished";
    return {};
  }
  fs::path dir_;
  std::unique_ptr<net::Server> server_;
  uint16_t port_ = 0;
};

}  // namespace

TEST_F(JobsTest, OrbitJobYieldsTheReferenceFramesAsAZip) {
  json body = {{"dataset", "marschner-lobb"},
               {"width", 24},
               {"height", 20},
               {"format", "png"},
               {"camera_path", {{"orbit", {{"frames", 3}, {"distance", 2.4}, {"elevation", 15}}}}},
               {"tf", {{"colors", {{0, 0, 0, 0}, {1, 1, 0.5, 0.2}}}, {"opacity", {{0, 0}, {0.4, 0}, {1, 0.8}}}}}};
  auto r = post(body);
  ASSERT_EQ(r.status, 202) << r.body;
  json st = r.parse();
  std::string id = st["id"];
  EXPECT_EQ(r.headers["Location"], "/api/v1/jobs/" + id);
  EXPECT_EQ(st["frames_total"], 3);
  st = wait_done(id);
  ASSERT_EQ(st["state"], "done") << st.dump();
  EXPECT_EQ(st["frames_done"], 3);

  auto z = http_get(port_, "/api/v1/jobs/" + id + "/frames.zip");
  ASSERT_EQ(z.status, 200) << z.body;
  EXPECT_EQ(z.headers["Content-Type"], "application/zip");
  auto entries = read_stored_zip(z.body);
  ASSERT_EQ(entries.size(), 3u);

  // The frames the reference renderer makes of the job's cameras and TF.
  batch::Job job = batch::parse_job(body, "test", "");
  RendererConfig cfg;
  cfg.engine = Engine::Reference;
  cfg.threads = 2;
  cfg.pool_mb = 64;
  auto src = open_source("procedural:marschner-lobb?size=32", 64u << 20);
  auto renderer = make_renderer(src, cfg);
  const float bg[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i) {
    std::string name = job.frame_name(i);
    ASSERT_TRUE(entries.count(name)) << name;
    FrameStats fs_ = render_frame(*renderer, job.cameras[size_t(i)], job.tf_at(i, src->info().value_range), job.params);
    EXPECT_TRUE(fs_.converged);
    int w = 0, h = 0;
    auto got = decode_png_rgb8(std::vector<uint8_t>(entries[name].begin(), entries[name].end()), &w, &h);
    EXPECT_EQ(w, 24);
    EXPECT_EQ(h, 20);
    EXPECT_EQ(got, to_rgb8(renderer->image(), bg)) << name;
  }
  // The output lives in the server's jobs folder, with no temporary left behind.
  EXPECT_TRUE(fs::exists(dir_ / id / "frames.zip"));
  for (auto& e : fs::recursive_directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  // An MP4 only where ffmpeg is installed.
  auto m = http_get(port_, "/api/v1/jobs/" + id + "/frames.mp4");
  if (st["mp4"].get<bool>()) {
    EXPECT_EQ(m.status, 200);
    EXPECT_EQ(m.headers["Content-Type"], "video/mp4");
  } else {
    EXPECT_EQ(m.status, 404);
    EXPECT_NE(m.body.find("ffmpeg"), std::string::npos) << m.body;
  }
}

TEST_F(JobsTest, KeyframeJobFollowsItsCameras) {
  json body = {{"dataset", "mandelbulb"},
               {"width", 16},
               {"height", 16},
               {"format", "png"},
               {"camera_path",
                {{"keyframes",
                  {{{"frame", 0}, {"eye", {0, 0, 2.5}}, {"target", {0, 0, 0}}},
                   {{"frame", 1}, {"eye", {2.5, 0, 0}}, {"target", {0, 0, 0}}}}}}}};
  auto r = post(body);
  ASSERT_EQ(r.status, 202) << r.body;
  json st = wait_done(r.parse()["id"]);
  ASSERT_EQ(st["state"], "done") << st.dump();
  auto entries = read_stored_zip(http_get(port_, "/api/v1/jobs/" + st["id"].get<std::string>() + "/frames.zip").body);
  ASSERT_EQ(entries.size(), 2u);
  EXPECT_NE(entries["frame_00000.png"], entries["frame_00001.png"]);  // two views, two pictures
}

TEST_F(JobsTest, BadJobsGetReasons) {
  auto expect = [&](const std::string& body, int status, const std::string& needle) {
    auto r = http_request(port_, http::verb::post, "/api/v1/jobs", body);
    EXPECT_EQ(r.status, status) << body << " -> " << r.body;
    EXPECT_NE(r.body.find(needle), std::string::npos) << r.body;
  };
  const std::string orbit = R"("camera_path": {"orbit": {"frames": 2}})";
  expect("{nope", 400, "malformed_json");
  expect(R"({"dataset": "marschner-lobb", "width": 0, "height": 8, )" + orbit + "}", 400, "width");
  expect(R"({"dataset": "marschner-lobb", "width": 8, "height": 8, "camera_path": {}})", 400, "camera_path");
  expect(R"({"dataset": "marschner-lobb", "width": 8, "height": 8, "options": {"engine": "vulkan"}, )" + orbit + "}",
         400, "options.engine");
  expect(R"({"dataset": "marschner-lobb", "width": 8, "height": 8, "camera_path": {"orbit": {"frames": 100000}}})",
         400, "frames");
  expect(R"({"dataset": "no-such", "width": 8, "height": 8, )" + orbit + "}", 404, "unknown_dataset");
  EXPECT_EQ(http_get(port_, "/api/v1/jobs/j0000000000000000").status, 404);
  EXPECT_EQ(http_get(port_, "/api/v1/jobs/j0000000000000000/frames.zip").status, 404);
  EXPECT_EQ(http_get(port_, "/api/v1/jobs").status, 405);
  EXPECT_EQ(http_get(port_, "/livez").status, 200);
}
