// The server on loopback, driven over real sockets: every endpoint, streams, flow control,
// bad input, limits, tokens, concurrency. Expected pictures come from the reference renderer
// run here in the test, never from the server.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "client.h"
#include "core/camera.h"
#include "core/dtype.h"
#include "core/image.h"
#include "core/tf.h"
#include "image/encode.h"
#include "render/frame_renderer.h"
#include "store/brick_source.h"

using namespace gridleap;
using namespace gridleap::test;
using namespace std::chrono_literals;

namespace {

// What the reference renderer makes of a scene, as 8-bit RGB over black.
std::vector<uint8_t> reference_rgb(const std::string& spec, const Camera& cam, const TransferFunction& tf,
                                   const FrameParams& p) {
  RendererConfig cfg;
  cfg.engine = Engine::Reference;
  cfg.threads = 2;
  cfg.pool_mb = 64;
  auto r = make_renderer(open_source(spec, 64u << 20), cfg);
  FrameStats st = render_frame(*r, cam, tf, p);
  EXPECT_TRUE(st.converged);
  const float bg[3] = {0, 0, 0};
  return to_rgb8(r->image(), bg);
}

std::vector<uint8_t> reference_rgb(const std::string& spec, const Camera& cam, const TransferFunction& tf,
                                   int w, int h, bool shading = false) {
  FrameParams p;
  p.width = w;
  p.height = h;
  p.shading = shading;
  return reference_rgb(spec, cam, tf, p);
}

std::vector<uint8_t> decode_rgb(const Message& m, int* w, int* h) {
  return m.h.codec == net::Codec::Png ? decode_png_rgb8(m.payload, w, h) : decode_jpeg_rgb8(m.payload, w, h);
}

Camera orbit(double angle, double r = 2.2) {
  Camera c;
  c.eye = {r * std::sin(angle), 0.4, r * std::cos(angle)};
  return c;
}

json camera_json(const Camera& c) { return camera_to_json(c); }

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto cfg = test_config();
    adjust(cfg);
    server_ = std::make_unique<net::Server>(cfg);
    server_->start();
    port_ = server_->port();
  }
  void TearDown() override { server_.reset(); }
  virtual void adjust(net::ServerConfig&) {}
  std::unique_ptr<net::Server> server_;
  uint16_t port_ = 0;
  const std::string ml_ = "procedural:marschner-lobb?size=32";
};

}  // namespace

TEST_F(ServerTest, HealthAndMetrics) {
  EXPECT_EQ(http_get(port_, "/livez").status, 200);
  EXPECT_EQ(http_get(port_, "/readyz").status, 200);
  auto m = http_get(port_, "/metrics");
  ASSERT_EQ(m.status, 200);
  for (const char* name : {"gridleap_sessions", "gridleap_frames_sent_total", "gridleap_passes_total",
                           "gridleap_bytes_sent_total", "gridleap_cache_hit_ratio", "gridleap_pool_occupancy_ratio",
                           "gridleap_bricks_paged_total"})
    EXPECT_NO_THROW(metric(m.body, name)) << name;
  EXPECT_NE(m.body.find("gridleap_frame_latency_seconds_bucket{kind=\"first\",le=\"+Inf\"}"), std::string::npos);
  EXPECT_NE(m.body.find("gridleap_frame_latency_seconds_count{kind=\"converged\"}"), std::string::npos);
}

TEST_F(ServerTest, OpenApiAndProtoAndWebClient) {
  auto r = http_get(port_, "/openapi.json");
  ASSERT_EQ(r.status, 200);
  json api = r.parse();
  for (const char* p : {"/livez", "/readyz", "/metrics", "/api/v1/datasets", "/api/v1/datasets/{id}",
                        "/api/v1/datasets/{id}/histogram", "/api/v1/render", "/api/v1/stream"})
    EXPECT_TRUE(api["paths"].contains(p)) << p;
  auto s = http_get(port_, "/proto/schemas/camera.schema.json");
  ASSERT_EQ(s.status, 200);
  EXPECT_EQ(s.parse()["$id"], "camera.schema.json");
  auto page = http_get(port_, "/");
  ASSERT_EQ(page.status, 200);
  EXPECT_NE(page.headers["Content-Type"].find("text/html"), std::string::npos);
  EXPECT_NE(page.body.find("<canvas"), std::string::npos);
  EXPECT_EQ(http_get(port_, "/main.js").headers["Content-Type"].substr(0, 15), "text/javascript");
  EXPECT_EQ(http_get(port_, "/../CMakeLists.txt").status, 404);
  EXPECT_EQ(http_get(port_, "/tests/package.json").status, 404);
  EXPECT_EQ(http_get(port_, "/api/v1/nothing").status, 404);
}

TEST_F(ServerTest, DatasetsMatchTheirSources) {
  auto r = http_get(port_, "/api/v1/datasets");
  ASSERT_EQ(r.status, 200) << r.body;
  json list = r.parse();
  ASSERT_TRUE(list.is_array());
  std::set<std::string> ids;
  for (auto& d : list) ids.insert(d["id"]);
  EXPECT_TRUE(ids.count("marschner-lobb"));
  EXPECT_TRUE(ids.count("mandelbulb"));
  auto src = open_source(ml_);
  const SourceInfo& info = src->info();
  json d = http_get(port_, "/api/v1/datasets/marschner-lobb").parse();
  EXPECT_EQ(d["dims"], json({info.dims[0], info.dims[1], info.dims[2]}));
  EXPECT_EQ(d["dtype"], dtype_name(info.dtype));
  EXPECT_EQ(d["levels"].size(), info.levels.size());
  EXPECT_DOUBLE_EQ(d["value_range"][0].get<double>(), info.value_range[0]);
  EXPECT_DOUBLE_EQ(d["value_range"][1].get<double>(), info.value_range[1]);
  EXPECT_EQ(d["kind"], "procedural");
  EXPECT_EQ(http_get(port_, "/api/v1/datasets/nope").status, 404);
  EXPECT_EQ(http_get(port_, "/api/v1/datasets/..%2Fetc").status, 404);
}

TEST_F(ServerTest, HistogramCountsTheVoxels) {
  auto r = http_get(port_, "/api/v1/datasets/marschner-lobb/histogram?bins=16");
  ASSERT_EQ(r.status, 200) << r.body;
  json h = r.parse();
  ASSERT_EQ(h["counts"].size(), 16u);
  // Recount independently: every voxel of that level into 16 bins.
  auto src = open_source(ml_);
  const SourceInfo& info = src->info();
  int level = h["level"];
  Dims3 dims = info.levels[level].dims;
  size_t n = size_t(dims[0] * dims[1] * dims[2]);
  std::vector<uint8_t> buf(n * dtype_size(info.dtype));
  src->read_box(level, {0, 0, 0}, dims, buf.data());
  std::vector<uint64_t> counts(16, 0);
  double lo = info.value_range[0], hi = info.value_range[1];
  for (size_t i = 0; i < n; ++i) {
    double v = load_voxel(buf.data(), info.dtype, i);
    int b = std::min(15, std::max(0, int(std::floor((v - lo) / (hi - lo) * 16))));
    counts[b]++;
  }
  EXPECT_EQ(h["counts"].get<std::vector<uint64_t>>(), counts);
  EXPECT_EQ(h["voxels"].get<size_t>(), n);
  EXPECT_EQ(http_get(port_, "/api/v1/datasets/marschner-lobb/histogram?bins=0").status, 400);
}

TEST_F(ServerTest, RenderEqualsTheReferenceRenderer) {
  Camera cam = orbit(0.7);
  TransferFunction tf = default_tf();
  json req = {{"dataset", "marschner-lobb"}, {"camera", camera_json(cam)}, {"tf", tf_to_json(tf)},
              {"width", 40}, {"height", 32}, {"format", "png"}};
  auto r = http_request(port_, http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.headers["Content-Type"], "image/png");
  json stats = json::parse(r.headers["X-Gridleap-Stats"]);
  EXPECT_TRUE(stats["converged"].get<bool>());
  EXPECT_GE(stats["passes"].get<int>(), 1);
  int w = 0, h = 0;
  auto got = decode_png_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w, &h);
  EXPECT_EQ(w, 40);
  EXPECT_EQ(h, 32);
  EXPECT_EQ(got, reference_rgb(ml_, cam, tf, 40, 32));
  // Other formats.
  req["format"] = "jpeg";
  req["quality"] = 80;
  r = http_request(port_, http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.headers["Content-Type"], "image/jpeg");
  decode_jpeg_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w, &h);
  EXPECT_EQ(w, 40);
  req["format"] = "exr";
  r = http_request(port_, http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(r.status, 200);
  ImageRGBA exr = decode_exr_rgba(std::vector<uint8_t>(r.body.begin(), r.body.end()));
  EXPECT_EQ(exr.width, 40);
  EXPECT_EQ(exr.height, 32);
}

TEST_F(ServerTest, RenderRejectsBadRequestsWithReasons) {
  auto post = [&](const std::string& body) { return http_request(port_, http::verb::post, "/api/v1/render", body); };
  auto expect = [&](const std::string& body, int status, const std::string& needle) {
    auto r = post(body);
    EXPECT_EQ(r.status, status) << body << " -> " << r.body;
    EXPECT_NE(r.body.find(needle), std::string::npos) << r.body;
  };
  expect("{not json", 400, "malformed_json");
  expect(R"({"dataset": "marschner-lobb", "width": 0})", 400, "width");
  expect(R"({"dataset": "marschner-lobb", "width": 9000})", 400, "width");
  expect(R"({"dataset": "marschner-lobb", "colour": 1})", 400, "colour");
  expect(R"({"dataset": "no-such-thing"})", 404, "unknown_dataset");
  expect(R"({"dataset": "../../etc/passwd"})", 400, "dataset");
  expect(R"({"dataset": "marschner-lobb", "camera": {"eye": [0,0,0]}})", 400, "coincide");
  expect(R"({"dataset": "marschner-lobb", "camera": {"eye": [0,0,2], "up": [0,0,0]}})", 400, "up");
  // JSON has no infinities or NaN: an overflowing number is malformed JSON.
  expect(R"({"dataset": "marschner-lobb", "camera": {"eye": [0,0,1e999]}})", 400, "overflow");
  expect(R"({"dataset": "marschner-lobb", "camera": {"eye": [0,0,NaN]}})", 400, "malformed_json");
  expect(R"({"dataset": "marschner-lobb", "tf": {"colors": [[1,0,0,0],[0,1,1,1]], "opacity": [[0,0],[1,1]]}})", 400,
         "sorted");
  expect(R"({"dataset": "marschner-lobb", "format": "gif"})", 400, "format");
  std::string big = R"({"dataset": "marschner-lobb", "pad": ")" + std::string(70000, 'x') + "\"}";
  EXPECT_EQ(post(big).status, 413);
  auto g = http_get(port_, "/api/v1/render");
  EXPECT_EQ(g.status, 405);
  EXPECT_EQ(http_get(port_, "/livez").status, 200);  // and the server carries on
}

// Rendering model sections 8-11 over a real socket: each bad mode field is a 400 naming it, and
// a good request renders what the reference renderer makes of the same parameters.
TEST_F(ServerTest, RenderModesAndTheirBadInput) {
  auto expect = [&](const std::string& fields, const std::string& needle) {
    std::string body = R"({"dataset": "marschner-lobb", "width": 8, "height": 8, )" + fields + "}";
    auto r = http_request(port_, http::verb::post, "/api/v1/render", body);
    EXPECT_EQ(r.status, 400) << body << " -> " << r.body;
    EXPECT_NE(r.body.find(needle), std::string::npos) << body << " -> " << r.body;
  };
  std::string planes;
  for (int i = 0; i < 7; ++i) planes += std::string(i ? "," : "") + R"({"normal": [1, 0, 0], "offset": 0})";
  expect(R"("clip": [)" + planes + "]", "clip");
  expect(R"("clip": [{"normal": [0, 0, 0], "offset": 0}])", "clip[0].normal: must not be zero");
  expect(R"("crop": [0, 0.7, 0, 1, 0.2, 1])", "crop: u0y");
  expect(R"("mode": "iso", "iso": "half")", "iso");
  expect(R"("mode": "iso")", "iso: required by mode iso");
  expect(R"("mode": "xray")", "mode");
  expect(R"("slice": {"origin": [0, 0, 0], "right": [1, 0, 0], "up": [0.6, 0.8, 0], "width": 1})",
         "slice: right and up must be orthonormal");

  Camera cam = orbit(0.7);
  TransferFunction tf = default_tf();
  json req = {{"dataset", "marschner-lobb"}, {"camera", camera_json(cam)}, {"tf", tf_to_json(tf)}, {"width", 40},
              {"height", 32}, {"format", "png"}, {"full_res", true}, {"mode", "mip"}, {"jitter", true},
              {"clip", {{{"normal", {1, 0, 0}}, {"offset", 0.1}}}}};
  auto r = http_request(port_, http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(r.status, 200) << r.body;
  int w = 0, h = 0;
  auto got = decode_png_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w, &h);
  FrameParams p;
  p.width = 40;
  p.height = 32;
  p.full_res = true;
  p.modes.mode = Mode::Mip;
  p.modes.jitter = true;
  p.modes.clip = {ClipPlane{{1, 0, 0}, 0.1}};
  EXPECT_EQ(got, reference_rgb(ml_, cam, tf, p));
  EXPECT_NE(got, reference_rgb(ml_, cam, tf, 40, 32));
}

TEST_F(ServerTest, StreamConvergesToTheReferenceImage) {
  StreamClient c(port_);
  json welcome = c.hello();
  EXPECT_EQ(welcome["protocol"], 1);
  EXPECT_EQ(welcome["limits"]["max_unacked_frames"], 2);
  c.send({{"type", "viewport"}, {"width", 40}, {"height", 30}, {"id", 1}});
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}, {"id", 2}});
  json opened = c.expect("opened").j;
  EXPECT_EQ(opened["dataset"]["id"], "marschner-lobb");
  std::vector<Message> seen;
  Message f = c.read_until([](const Message& m) { return m.binary && (m.h.flags & net::kFlagConverged); }, true,
                           120s, &seen);
  EXPECT_EQ(f.h.input, 2u);
  EXPECT_EQ(f.h.codec, net::Codec::Png);
  EXPECT_EQ(f.h.width, 40u);
  EXPECT_EQ(f.h.height, 30u);
  int w, h;
  auto got = decode_rgb(f, &w, &h);
  EXPECT_EQ(got, reference_rgb(ml_, default_camera(), default_tf(), 40, 30));
  // Frames are numbered 1, 2, ... and passes grow within the frame.
  uint32_t seq = 0;
  int pass = 0;
  for (auto& m : seen)
    if (m.binary) {
      EXPECT_EQ(m.h.seq, ++seq);
      EXPECT_GT(int(m.h.pass), pass);
      pass = m.h.pass;
    }
  // Each frame is followed by its stats.
  auto st = c.expect("stats").j;
  EXPECT_EQ(st["seq"], f.h.seq);
  EXPECT_TRUE(st["converged"].get<bool>());
}

TEST_F(ServerTest, CameraChangeMidRefinementRestartsFromThePool) {
  StreamClient c(port_);
  c.start("mandelbulb", 64, 64);
  // A new view while the first frame is still being made (its first pass is under way).
  Camera cam = orbit(2.0, 1.8);
  c.send({{"type", "camera"}, {"camera", camera_json(cam)}, {"id", 7}, {"moving", false}});
  std::vector<Message> seen;
  Message f = c.read_until([](const Message& m) { return m.binary && (m.h.flags & net::kFlagConverged) && m.h.input == 7; },
                           true, 120s, &seen);
  // Once a frame of the new view arrived, no frame of the old one follows.
  bool switched = false;
  for (auto& m : seen)
    if (m.binary) {
      if (m.h.input == 7) switched = true;
      else EXPECT_FALSE(switched) << "old view after the new one";
    }
  int w, h;
  EXPECT_EQ(decode_rgb(f, &w, &h), reference_rgb("procedural:mandelbulb?size=48", cam, default_tf(), 64, 64));
}

TEST_F(ServerTest, MovingFramesAreCheaperThenSharpen) {
  StreamClient c(port_);
  c.start("marschner-lobb", 64, 48);
  c.send({{"type", "options"}, {"quality", {{"moving", 40}, {"still", 85}}}, {"still_format", "jpeg"},
          {"moving_scale", 0.5}, {"settle_ms", 50}});
  c.converged_frame(0);
  c.send({{"type", "camera"}, {"camera", camera_json(orbit(0.3))}, {"id", 11}});
  Message mv = c.read_until([](const Message& m) { return m.binary && m.h.input == 11; });
  EXPECT_TRUE(mv.h.flags & net::kFlagMoving);
  EXPECT_EQ(mv.h.width, 32u);
  EXPECT_EQ(mv.h.height, 24u);
  EXPECT_EQ(mv.h.codec, net::Codec::Jpeg);
  EXPECT_EQ(mv.h.quality, 40);
  Message still = c.converged_frame(11);
  EXPECT_FALSE(still.h.flags & net::kFlagMoving);
  EXPECT_EQ(still.h.width, 64u);
  EXPECT_EQ(still.h.codec, net::Codec::Jpeg);
  EXPECT_EQ(still.h.quality, 85);
}

TEST_F(ServerTest, NeverAckingClientGetsTwoFramesAndServerStaysFlat) {
  StreamClient c(port_);
  c.start("marschner-lobb", 48, 48);
  int frames = 0;
  auto drain = [&](std::chrono::milliseconds t) {
    while (auto m = c.read(t))
      if (m->binary) frames++;
  };
  drain(1500ms);
  uint64_t rss0 = rss_bytes();
  for (int i = 1; i <= 150; ++i) {
    c.send({{"type", "camera"}, {"camera", camera_json(orbit(0.02 * i))}, {"id", i}, {"moving", i % 2 == 0}});
    drain(5ms);
  }
  drain(2000ms);
  EXPECT_EQ(frames, 2) << "more frames than the unacknowledged limit";
  std::string m = http_get(port_, "/metrics").body;
  // At most the one pending frame waits: a 48x48 picture is a few KiB.
  EXPECT_LT(metric(m, "gridleap_send_queue_bytes"), 64 * 1024);
  EXPECT_GT(metric(m, "gridleap_frames_skipped_total"), 0);
  EXPECT_LT(double(rss_bytes()) - double(rss0), 64.0 * (1 << 20));
  // Acknowledging releases the newest picture, which is the last view's.
  c.send({{"type", "ack"}, {"seq", 2}});
  Message f = c.converged_frame(150);
  EXPECT_EQ(f.h.seq, 3u);
}

TEST_F(ServerTest, BadStreamInputGetsErrorsAndTheSessionGoesOn) {
  StreamClient c(port_);
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}});
  c.expect_error("hello_required");
  c.hello();
  c.send_text("{oops");
  c.expect_error("malformed_json");
  c.send_text("[1,2]");
  c.expect_error("schema");
  c.send({{"type", "teleport"}});
  c.expect_error("bad_message");
  c.send({{"type", "open"}, {"dataset", "no-such"}});
  c.expect_error("unknown_dataset");
  c.send({{"type", "open"}, {"dataset", "../../etc/passwd"}});
  c.expect_error("schema");
  c.send({{"type", "camera"}, {"camera", {{"eye", {0, 0}}}}});
  c.expect_error("schema");
  c.send({{"type", "camera"}, {"camera", {{"eye", {0, 0, 0}}}}});
  c.expect_error("bad_camera");
  c.send({{"type", "camera"}, {"camera", {{"eye", {0, 0, 2}}, {"up", {0, 0, 0}}}}});
  c.expect_error("bad_camera");
  c.send({{"type", "camera"}, {"camera", {{"eye", {0, 0, 2}}, {"up", {0, 0, 1}}}}});
  c.expect_error("bad_camera");
  c.send_text(R"({"type":"camera","camera":{"eye":[0,0,1e999]}})");
  c.expect_error("malformed_json");
  c.send_text(R"({"type":"camera","camera":{"eye":[0,0,NaN]}})");
  c.expect_error("malformed_json");
  c.send({{"type", "tf"}, {"tf", {{"colors", {{0.5, 0, 0, 0}, {0.2, 1, 1, 1}}}, {"opacity", {{0, 0}, {1, 1}}}}}});
  c.expect_error("bad_tf");
  c.send({{"type", "tf"}, {"tf", {{"colors", {{0, 0, 0, 0}}}, {"opacity", {{0, 2}}}}}});
  c.expect_error("bad_tf");
  c.send({{"type", "viewport"}, {"width", 9000}, {"height", 10}});
  c.expect_error("schema");
  c.send({{"type", "viewport"}, {"width", 5000}, {"height", 10}, {"dpr", 2}});
  c.expect_error("bad_viewport");
  c.send({{"type", "ack"}, {"seq", 99}});
  c.expect_error("bad_message");
  c.send_binary({1, 2, 3});
  c.expect_error("bad_message");
  // After all that, the session streams as if nothing happened.
  c.send({{"type", "viewport"}, {"width", 24}, {"height", 24}});
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}, {"id", 5}});
  c.expect("opened");
  c.converged_frame(5);
}

TEST_F(ServerTest, OversizedMessageClosesOnlyThatStream) {
  StreamClient bystander(port_);
  bystander.start("marschner-lobb", 24, 24);
  bystander.converged_frame(0);
  {
    StreamClient c(port_);
    c.hello();
    c.send_text(R"({"type":"hello","protocol":1,"client":")" + std::string(70000, 'x') + "\"}");
    EXPECT_THROW(c.read_until([](const Message&) { return false; }, true, 10s), beast::system_error);
  }
  bystander.send({{"type", "camera"}, {"camera", camera_json(orbit(1))}, {"id", 3}, {"moving", false}});
  bystander.converged_frame(3);
}

TEST_F(ServerTest, WrongProtocolVersionIsFatal) {
  StreamClient c(port_);
  c.send({{"type", "hello"}, {"protocol", 9}});
  auto e = c.expect_error("protocol_version");
  EXPECT_TRUE(e.j.value("fatal", false));
  EXPECT_THROW(c.read_until([](const Message&) { return false; }, true, 10s), beast::system_error);
}

class RateLimitTest : public ServerTest {
  void adjust(net::ServerConfig& c) override { c.max_messages_per_second = 20; }
};

TEST_F(RateLimitTest, FloodIsDroppedWithAnError) {
  StreamClient c(port_);
  c.hello();
  for (int i = 0; i < 100; ++i) c.send({{"type", "options"}, {"shading", false}});
  c.expect_error("rate_limited");
  std::this_thread::sleep_for(1500ms);
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}});
  c.expect("opened");
}

// A client over the rate still gets its frames: its ack is not dropped with the flood. Dropped,
// the two frames it leaves unacknowledged would hold back every later frame for good.
TEST_F(RateLimitTest, AcksAreNeverDropped) {
  StreamClient c(port_);
  c.start("marschner-lobb", 24, 24);
  auto converged_of = [](uint32_t input) {
    return [input](const Message& m) { return m.binary && m.h.input == input && (m.h.flags & net::kFlagConverged); };
  };
  c.read_until(converged_of(0), false);
  c.send({{"type", "camera"}, {"camera", camera_json(orbit(0.5))}, {"id", 1}, {"moving", false}});
  Message second = c.read_until(converged_of(1), false);  // two frames unacknowledged now
  c.send({{"type", "camera"}, {"camera", camera_json(orbit(1.0))}, {"id", 2}, {"moving", false}});
  for (int i = 0; i < 100; ++i) c.send({{"type", "options"}, {"shading", false}});
  c.send({{"type", "ack"}, {"seq", second.h.seq}});
  c.expect_error("rate_limited");
  c.read_until(converged_of(2), true, 10s);
}

class SessionLimitTest : public ServerTest {
  void adjust(net::ServerConfig& c) override { c.max_sessions = 2; }
};

TEST_F(SessionLimitTest, BeyondMaxSessions503) {
  StreamClient a(port_), b(port_);
  a.hello();
  b.hello();
  try {
    StreamClient c(port_);
    ADD_FAILURE() << "third session accepted";
  } catch (const beast::system_error& e) {
    EXPECT_EQ(e.code(), websocket::error::upgrade_declined) << e.what();
  }
  // A plain upgrade request shows the status.
  auto r = http_request(port_, http::verb::get, "/api/v1/stream", "",
                        {{"Connection", "Upgrade"}, {"Upgrade", "websocket"}, {"Sec-WebSocket-Version", "13"},
                         {"Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="}});
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("too_many_sessions"), std::string::npos);
}

class TokenTest : public ServerTest {
  void adjust(net::ServerConfig& c) override { c.token = "s3cret-token"; }
};

TEST_F(TokenTest, EveryCallNeedsTheToken) {
  EXPECT_EQ(http_get(port_, "/livez").status, 200);
  EXPECT_EQ(http_get(port_, "/api/v1/datasets").status, 401);
  EXPECT_EQ(http_get(port_, "/metrics").status, 401);
  EXPECT_EQ(http_get(port_, "/api/v1/datasets", {{"Authorization", "Bearer wrong"}}).status, 401);
  EXPECT_EQ(http_get(port_, "/api/v1/datasets", {{"Authorization", "Bearer s3cret-token"}}).status, 200);
  EXPECT_EQ(http_request(port_, http::verb::post, "/api/v1/render", R"({"dataset":"marschner-lobb"})").status, 401);
  {
    StreamClient c(port_);
    c.send({{"type", "hello"}, {"protocol", 1}, {"token", "nope"}});
    c.expect_error("unauthorized");
    EXPECT_THROW(c.read_until([](const Message&) { return false; }, true, 10s), beast::system_error);
  }
  {
    StreamClient c(port_);
    c.send({{"type", "hello"}, {"protocol", 1}});
    c.expect_error("unauthorized");
  }
  {
    StreamClient c(port_);
    c.send({{"type", "hello"}, {"protocol", 1}, {"token", "s3cret-token"}});
    c.expect("welcome");
  }
  {
    StreamClient c(port_, std::string("s3cret-token"));
    c.send({{"type", "hello"}, {"protocol", 1}});
    c.expect("welcome");
  }
  EXPECT_THROW(StreamClient(port_, std::string("wrong")), beast::system_error);
}

TEST(ServerConfig, NonLoopbackNeedsAToken) {
  auto cfg = test_config();
  cfg.host = "0.0.0.0";
  EXPECT_THROW(net::Server s(cfg), UsageError);
  std::string h;
  uint16_t p;
  net::parse_listen("127.0.0.1:9000", &h, &p);
  EXPECT_EQ(h, "127.0.0.1");
  EXPECT_EQ(p, 9000);
  net::parse_listen("[::1]:80", &h, &p);
  EXPECT_EQ(h, "::1");
  EXPECT_THROW(net::parse_listen("127.0.0.1:99999", &h, &p), UsageError);
  EXPECT_THROW(net::parse_listen("example.com:80", &h, &p), UsageError);
  EXPECT_TRUE(net::is_loopback_host("127.0.0.2"));
  EXPECT_FALSE(net::is_loopback_host("10.0.0.1"));
}

TEST_F(ServerTest, EightSessionsTwoHundredUpdatesEach) {
  constexpr int kSessions = 8, kUpdates = 200;
  std::atomic<int> errors{0}, done{0};
  std::vector<std::string> problems(kSessions);
  uint64_t rss0 = rss_bytes();
  std::vector<std::thread> threads;
  for (int s = 0; s < kSessions; ++s)
    threads.emplace_back([&, s] {
      try {
        StreamClient c(port_);
        c.start(s % 2 ? "marschner-lobb" : "mandelbulb", 32, 32);
        for (int i = 1; i <= kUpdates; ++i) {
          c.send({{"type", "camera"}, {"camera", camera_json(orbit(0.03 * i + s))}, {"id", i}});
          while (auto m = c.read(1ms)) {
            if (m->binary) c.send({{"type", "ack"}, {"seq", m->h.seq}});
            if (m->type() == "error") {
              errors++;
              problems[s] = m->j.dump();
            }
          }
        }
        c.send({{"type", "camera"}, {"camera", camera_json(orbit(1.0 + s))}, {"id", 1000}, {"moving", false}});
        c.read_until([&](const Message& m) {
          if (m.type() == "error") {
            errors++;
            problems[s] = m.j.dump();
          }
          return m.binary && (m.h.flags & net::kFlagConverged) && m.h.input == 1000;
        });
        done++;
      } catch (const std::exception& e) {
        problems[s] = e.what();
      }
    });
  for (auto& t : threads) t.join();
  for (int s = 0; s < kSessions; ++s) EXPECT_EQ(problems[s], "") << "session " << s;
  EXPECT_EQ(errors.load(), 0);
  EXPECT_EQ(done.load(), kSessions);
  std::string m = http_get(port_, "/metrics").body;
  EXPECT_LT(metric(m, "gridleap_send_queue_bytes"), 8 * 64 * 1024);
  EXPECT_LT(double(rss_bytes()) - double(rss0), 256.0 * (1 << 20));
  EXPECT_GE(metric(m, "gridleap_sessions_total"), kSessions);
}

