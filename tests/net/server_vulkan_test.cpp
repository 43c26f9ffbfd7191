// The server with the Vulkan engine. The reference engine converges every frame in one pass, so
// only here do streams carry intermediate passes: the refinement protocol, cancellation by a
// camera change, and fair scheduling between sessions are shown on frames that really refine.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "client.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/tf.h"
#include "image/encode.h"
#include "image_compare.h"
#include "render/frame_renderer.h"
#include "store/brick_source.h"

using namespace gridleap;
using namespace gridleap::test;
using namespace std::chrono_literals;

namespace {

// 128^3 voxels at 16^3 bricks with a 16-entry request table: a cold 64x64 frame takes about 6
// passes, a 128x128 one about 17 (measured on lavapipe), yet each pass stays well under 0.2 s
// under ASan.
const char* kBulb = "procedural:mandelbulb?size=128";
const char* kLobb = "procedural:marschner-lobb?size=32";

RendererConfig vulkan_config() {
  RendererConfig c;
  c.engine = Engine::Vulkan;
  c.brick = 16;
  c.pool_mb = 16;
  c.hash_size = 16;
  c.threads = 2;
  return c;
}

Camera orbit(double angle, double r = 2.2) {
  Camera c;
  c.eye = {r * std::sin(angle), 0.4, r * std::cos(angle)};
  return c;
}

std::vector<uint8_t> reference_rgb(const std::string& spec, const Camera& cam, int w, int h, bool full_res = false) {
  RendererConfig cfg;
  cfg.engine = Engine::Reference;
  cfg.threads = 2;
  cfg.pool_mb = 64;
  auto r = make_renderer(open_source(spec, 64u << 20), cfg);
  FrameParams p;
  p.width = w;
  p.height = h;
  p.full_res = full_res;
  FrameStats st = render_frame(*r, cam, default_tf(), p);
  EXPECT_TRUE(st.converged);
  const float bg[3] = {0, 0, 0};
  return to_rgb8(r->image(), bg);
}

double mean_abs_diff(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  EXPECT_EQ(a.size(), b.size());
  if (a.size() != b.size() || a.empty()) return 1e9;
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += std::abs(int(a[i]) - int(b[i]));
  return s / double(a.size());
}

std::vector<uint8_t> decode_rgb(const Message& m) {
  int w = 0, h = 0;
  return m.h.codec == net::Codec::Png ? decode_png_rgb8(m.payload, &w, &h) : decode_jpeg_rgb8(m.payload, &w, &h);
}

bool converged(const Message& m) { return m.binary && (m.h.flags & net::kFlagConverged); }

class ServerVulkanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // lavapipe may be missing on a machine; the engine says so by throwing at creation.
    try {
      make_renderer(open_source(kLobb, 16u << 20), vulkan_config());
    } catch (const Error& e) {
      GTEST_SKIP() << "the Vulkan engine cannot run here: " << e.what();
    }
    auto cfg = test_config();
    cfg.renderer = vulkan_config();
    cfg.procedural = {kBulb, kLobb};
    server_ = std::make_unique<net::Server>(cfg);
    server_->start();
    port_ = server_->port();
  }
  void TearDown() override { server_.reset(); }
  std::unique_ptr<net::Server> server_;
  uint16_t port_ = 0;
};

}  // namespace

// POST /api/v1/render on the Vulkan engine, for a cold and then a warm renderer, against the
// reference engine's picture of the same scene (PSNR over the pixels the volume covers): at full
// resolution and on the default level choice (rendering-model §12 in both engines) as close as
// the engines' arithmetic allows (about 64 dB on lavapipe).
TEST_F(ServerVulkanTest, RenderEndpointMatchesTheReferenceEngine) {
  for (const char* id : {"mandelbulb", "marschner-lobb", "mandelbulb"}) {
    for (bool full_res : {true, false}) {
      SCOPED_TRACE(std::string(id) + (full_res ? " full_res" : " adaptive"));
      Camera cam = orbit(0.9);
      json req = {{"dataset", id}, {"camera", camera_to_json(cam)}, {"width", 96}, {"height", 64},
                  {"format", "png"}, {"full_res", full_res}};
      auto r = http_request(port_, http::verb::post, "/api/v1/render", req.dump());
      ASSERT_EQ(r.status, 200) << r.body;
      int w = 0, h = 0;
      auto got = decode_png_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w, &h);
      ASSERT_EQ(w, 96);
      ASSERT_EQ(h, 64);
      auto p = covered_psnr(got, reference_rgb(id == std::string("mandelbulb") ? kBulb : kLobb, cam, 96, 64, full_res));
      std::printf("%s %s: %s\n", id, full_res ? "full_res" : "adaptive", describe(p).c_str());
      EXPECT_GT(p.covered, 0.05);
      EXPECT_GE(p.db, 50.0) << describe(p);
    }
  }
}

TEST_F(ServerVulkanTest, ColdFrameStreamsItsPassesThenConverges) {
  StreamClient c(port_);
  c.start("mandelbulb", 64, 64);
  std::vector<Message> seen;
  Message f = c.read_until(converged, true, 60s, &seen);
  std::vector<Message> frames;
  for (auto& m : seen)
    if (m.binary) frames.push_back(m);
  ASSERT_GE(frames.size(), 2u) << "the cold frame came without intermediate passes";
  uint32_t seq = 0;
  int pass = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto& h = frames[i].h;
    EXPECT_EQ(h.seq, ++seq);
    EXPECT_GT(int(h.pass), pass) << "passes of one frame must grow";
    pass = h.pass;
    EXPECT_EQ(h.input, 0u);
    EXPECT_FALSE(h.flags & net::kFlagMoving);
    EXPECT_EQ(bool(h.flags & net::kFlagConverged), i + 1 == frames.size()) << "frame " << i;
    EXPECT_EQ(h.width, 64u);
    EXPECT_EQ(h.height, 64u);
  }
  EXPECT_GT(int(f.h.pass), 1);
  EXPECT_EQ(f.h.codec, net::Codec::Png);
  // The engines differ in arithmetic, not in what they show: close to the reference, and the
  // first pass (coarse, and JPEG as intermediate passes are) further from it than the converged.
  auto ref = reference_rgb(kBulb, default_camera(), 64, 64);
  double d_last = mean_abs_diff(decode_rgb(f), ref);
  EXPECT_LT(d_last, 4.0);
  EXPECT_GT(mean_abs_diff(decode_rgb(frames[0]), ref), d_last);
  std::printf("frames %zu, converged after %d passes, diff first %.2f last %.2f\n", frames.size(), int(f.h.pass),
              mean_abs_diff(decode_rgb(frames[0]), ref), d_last);
}

namespace {
// A gauge's value in Prometheus text, or -1 when it is missing.
double gauge_value(const std::string& text, const std::string& name) {
  size_t at = 0;
  while ((at = text.find(name + " ", at)) != std::string::npos) {
    if (at == 0 || text[at - 1] == '\n') return std::stod(text.substr(at + name.size() + 1));
    at += name.size();
  }
  return -1;
}
}  // namespace

// Sessions share the device's brick pool, and /metrics counts it once: two sessions on a
// dataset report one pool's bytes (at most --pool-mb), with the slots their bricks fill.
TEST_F(ServerVulkanTest, MetricsCountTheSharedPoolOnce) {
  StreamClient a(port_), b(port_);
  a.start("mandelbulb", 64, 64);
  a.converged_frame(0);
  b.start("mandelbulb", 48, 48);
  b.converged_frame(0);
  auto m = http_get(port_, "/metrics");
  ASSERT_EQ(m.status, 200);
  double cap = gauge_value(m.body, "gridleap_pool_capacity_bytes");
  double resident = gauge_value(m.body, "gridleap_pool_resident_bytes");
  double occ = gauge_value(m.body, "gridleap_pool_occupancy_ratio");
  EXPECT_EQ(gauge_value(m.body, "gridleap_renderers"), 2.0);
  EXPECT_GT(cap, 0.5 * double(vulkan_config().pool_mb << 20));
  EXPECT_LE(cap, double(vulkan_config().pool_mb << 20)) << "one pool, not one a session";
  EXPECT_GT(resident, 0.0);
  EXPECT_LE(resident, cap);
  EXPECT_NEAR(occ, resident / cap, 1e-9);
}

TEST_F(ServerVulkanTest, CameraChangeMidRefinementCancelsTheOldFrame) {
  StreamClient c(port_);
  c.start("mandelbulb", 128, 128);
  Message first = c.read_until([](const Message& m) { return m.binary; });
  ASSERT_FALSE(first.h.flags & net::kFlagConverged) << "converged in one pass: nothing to cancel";
  Camera cam = orbit(2.0, 1.8);
  c.send({{"type", "camera"}, {"camera", camera_to_json(cam)}, {"id", 7}, {"moving", false}});
  std::vector<Message> seen;
  Message f = c.read_until([](const Message& m) { return converged(m) && m.h.input == 7; }, true, 60s, &seen);
  uint32_t seq = first.h.seq;
  int old_after = 0, new_pass = 0;
  bool switched = false;
  for (auto& m : seen) {
    if (!m.binary) continue;
    EXPECT_EQ(m.h.seq, ++seq);
    if (m.h.input == 7) {
      switched = true;
      // A new frame: its passes count from the start again.
      EXPECT_GT(int(m.h.pass), new_pass);
      new_pass = m.h.pass;
    } else {
      EXPECT_FALSE(switched) << "a frame of the old camera after the new one started";
      EXPECT_EQ(m.h.input, 0u);
      ++old_after;
    }
  }
  // Only what was already under way or in flight when the camera arrived: never the old frame's
  // whole remaining refinement (about 16 more passes).
  EXPECT_LE(old_after, 3);
  auto got = decode_rgb(f);
  double d_new = mean_abs_diff(got, reference_rgb(kBulb, cam, 128, 128));
  double d_old = mean_abs_diff(got, reference_rgb(kBulb, default_camera(), 128, 128));
  EXPECT_LT(d_new, 4.0);
  EXPECT_LT(d_new, d_old) << "the converged frame does not show the new camera";
  std::printf("old frames after the change %d, new frame passes %d, diff new %.2f old %.2f\n", old_after,
              int(f.h.pass), d_new, d_old);
}

TEST_F(ServerVulkanTest, RefinementOfOneSessionDoesNotStallAnother) {
  // A refines a cold 128x128 frame (about 17 passes) on its own thread; B, already warm, moves
  // its camera meanwhile. One render thread serves both, so if it ran A's frame to the end
  // first, B's first frame would wait for all of A's remaining passes.
  StreamClient b(port_);
  b.start("marschner-lobb", 24, 24);
  b.converged_frame(0);
  StreamClient a(port_);
  std::atomic<bool> a_refining{false};
  std::vector<Message> a_frames;
  std::string a_problem;
  std::thread ta([&] {
    try {
      a.start("mandelbulb", 128, 128);
      a.read_until(
          [&](const Message& m) {
            if (m.binary) {
              a_frames.push_back(m);
              a_refining = true;
            }
            return converged(m);
          },
          true, 60s);
    } catch (const std::exception& e) {
      a_problem = e.what();
      a_refining = true;
    }
  });
  while (!a_refining) std::this_thread::sleep_for(1ms);
  std::vector<double> b_first_ms;
  std::vector<std::pair<uint64_t, uint64_t>> b_waits;  // update sent, first frame encoded (unix us)
  uint64_t b_last_us = 0;
  std::string b_problem;
  try {
    for (int i = 1; i <= 3; ++i) {
      auto t0 = std::chrono::steady_clock::now();
      uint64_t sent_us = uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(
                                      std::chrono::system_clock::now().time_since_epoch())
                                      .count());
      b.send({{"type", "camera"}, {"camera", camera_to_json(orbit(0.5 * i))}, {"id", i}, {"moving", false}});
      Message m = b.read_until([&](const Message& m) { return m.binary && m.h.input == uint32_t(i); }, true, 30s);
      b_first_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      b_waits.emplace_back(sent_us, m.h.server_time_us);
      if (!converged(m)) m = b.converged_frame(uint32_t(i));
      b_last_us = m.h.server_time_us;
    }
  } catch (const std::exception& e) {
    b_problem = e.what();  // A's thread must still be joined
  }
  ta.join();
  ASSERT_EQ(b_problem, "");
  ASSERT_EQ(a_problem, "");
  ASSERT_FALSE(a_frames.empty());
  const Message& fa = a_frames.back();
  ASSERT_TRUE(converged(fa));
  ASSERT_GE(int(fa.h.pass), 6) << "A converged too quickly to show interleaving";
  // Counted in A's passes, not milliseconds, so a busy machine does not decide it: B waits for
  // at most the pass of A under way (one more of slack), never for A's remaining refinement.
  int worst_a_passes = 0;
  for (auto [sent, shown] : b_waits) {
    int n = 0;
    for (auto& m : a_frames) n += m.h.server_time_us > sent && m.h.server_time_us < shown;
    worst_a_passes = std::max(worst_a_passes, n);
  }
  EXPECT_LE(worst_a_passes, 2) << "B's update waited for that many of A's passes";
  double a_pass_ms = 0;
  for (auto& m : a_frames) a_pass_ms = std::max(a_pass_ms, m.h.render_us / 1000.0);
  double b_worst = *std::max_element(b_first_ms.begin(), b_first_ms.end());
  EXPECT_GT(fa.h.server_time_us, b_last_us) << "B's stills waited for A's convergence";
  std::printf("A: %d passes, longest %.0f ms; B update to first frame: worst %.0f ms, %d of A's passes\n",
              int(fa.h.pass), a_pass_ms, b_worst, worst_a_passes);
}

namespace {
// How far a picture is from constant over each aligned k x k block: the mean, over pixels, of
// the difference of their grey level from their block's mean (grey, as JPEG keeps luma sharper).
double blockiness(const std::vector<uint8_t>& rgb, int w, int h, int k) {
  double sum = 0;
  for (int by = 0; by < h; by += k)
    for (int bx = 0; bx < w; bx += k) {
      std::vector<double> g;
      for (int y = by; y < std::min(h, by + k); ++y)
        for (int x = bx; x < std::min(w, bx + k); ++x) {
          const uint8_t* p = &rgb[3 * (size_t(y) * w + x)];
          g.push_back((p[0] + p[1] + p[2]) / 3.0);
        }
      double m = 0;
      for (double v : g) m += v;
      m /= double(g.size());
      for (double v : g) sum += std::abs(v - m);
    }
  return sum / (double(w) * h);
}
}  // namespace

// A session's first frame on a dataset starts with a pass at 1/8 of the size (options.preview),
// scaled up: its first picture is constant over 8x8 blocks; the frames after it, and a session
// that asked for no preview, start at full size. Each converges to the reference's picture.
TEST_F(ServerVulkanTest, ColdSessionStartsWithAPreview) {
  const int W = 128, H = 128;
  auto first_and_converged = [&](StreamClient& c, uint32_t input) {
    std::vector<Message> seen;
    Message f = c.read_until([&](const Message& m) { return converged(m) && m.h.input == input; }, true, 60s, &seen);
    for (auto& m : seen)
      if (m.binary && m.h.input == input) return std::make_pair(decode_rgb(m), decode_rgb(f));
    return std::make_pair(std::vector<uint8_t>{}, std::vector<uint8_t>{});
  };
  auto ref = reference_rgb(kBulb, default_camera(), W, H);

  StreamClient a(port_);
  a.start("mandelbulb", W, H);
  auto [a_first, a_last] = first_and_converged(a, 0);
  ASSERT_EQ(a_first.size(), size_t(3 * W * H));
  double a_blocky = blockiness(a_first, W, H, 8);
  EXPECT_LT(mean_abs_diff(a_last, ref), 4.0);
  EXPECT_GT(blockiness(a_last, W, H, 8), 4 * a_blocky) << "the converged frame is as blocky as the preview";
  // A later frame of the same session: its bricks are resident, no preview.
  Camera cam = orbit(0.4);
  a.send({{"type", "camera"}, {"camera", camera_to_json(cam)}, {"id", 3}, {"moving", false}});
  auto [a2_first, a2_last] = first_and_converged(a, 3);
  double a2_blocky = blockiness(a2_first, W, H, 8);
  EXPECT_LT(mean_abs_diff(a2_last, reference_rgb(kBulb, cam, W, H)), 4.0);

  StreamClient b(port_);
  b.hello();
  b.send({{"type", "options"}, {"preview", 0}});
  b.send({{"type", "viewport"}, {"width", W}, {"height", H}});
  b.send({{"type", "open"}, {"dataset", "mandelbulb"}});
  b.expect("opened");
  auto [b_first, b_last] = first_and_converged(b, 0);
  double b_blocky = blockiness(b_first, W, H, 8);
  EXPECT_LT(mean_abs_diff(b_last, ref), 4.0);

  std::printf("blockiness of first pictures: cold with preview %.2f, warm %.2f, cold without %.2f\n", a_blocky,
              a2_blocky, b_blocky);
  EXPECT_GT(a2_blocky, 4 * a_blocky) << "a warm frame started with a preview";
  EXPECT_GT(b_blocky, 4 * a_blocky) << "preview 0 still previewed";
}
