// Benchmarks of the Vulkan renderer, disabled in the suite (performance is measured by commands
// printing JSON, not by timed tests). Run:
//   build/rel/tests/test_render --gtest_also_run_disabled_tests --gtest_filter='VulkanBench.*'
// Environment: GRIDLEAP_BENCH_SIZE=WxH (default 1920x1080), GRIDLEAP_BENCH_VIEWS (default 8),
// GRIDLEAP_VK_WORKGROUP=WxH (the raycast's workgroup shape).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sys/resource.h>

#include "render/vulkan_support_test.h"

namespace gridleap::test {
namespace {

// A head-like field on the MNI T1 grid: skin, skull and a textured brain inside an ellipsoid.
double head(double x, double y, double z) {
  double dx = (x - 0.5) / 0.42, dy = (y - 0.5) / 0.47, dz = (z - 0.45) / 0.45;
  double r = std::sqrt(dx * dx + dy * dy + dz * dz);
  if (r > 1.0) return 0.02;
  if (r > 0.95) return 0.35;                      // skin
  if (r > 0.88) return 0.15;                      // fat / CSF
  if (r > 0.82) return 0.9;                       // skull
  double tex = 0.5 + 0.5 * std::sin(40 * x) * std::sin(37 * y) * std::sin(31 * z);
  return 0.45 + 0.2 * tex;                        // grey / white matter
}

// CPU time of the whole process (the driver's threads included): on a shared CPU, steadier
// than wall time.
double cpu_ms() {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return (ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e3 + (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e3;
}

int env_int(const char* k, int d) {
  const char* v = std::getenv(k);
  return v && *v ? std::atoi(v) : d;
}

TEST(VulkanBench, DISABLED_MniRotation) {
  int W = 1920, H = 1080;
  if (const char* s = std::getenv("GRIDLEAP_BENCH_SIZE")) std::sscanf(s, "%dx%d", &W, &H);
  int views = env_int("GRIDLEAP_BENCH_VIEWS", 8);
  auto src = std::make_shared<MemorySource>(Dims3{197, 233, 189}, std::array<double, 3>{1, 1, 1}, head, true, 64);
  RendererConfig cfg;
  cfg.brick = env_int("GRIDLEAP_BENCH_BRICK", 32);
  cfg.pool_mb = uint64_t(env_int("GRIDLEAP_BENCH_POOL_MB", 96));
  auto t_init = std::chrono::steady_clock::now();
  auto r = make_vulkan_renderer(src, cfg);
  double init_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_init).count();
  TransferFunction tf;
  tf.colors = {{0, 0, 0, 0}, {0.3, 0.9, 0.6, 0.5}, {0.5, 0.8, 0.8, 0.8}, {1, 1, 1, 1}};
  tf.opacity = {{0, 0}, {0.1, 0}, {0.35, 0.02}, {0.5, 0.08}, {1, 0.6}};
  FrameParams p;
  p.width = W;
  p.height = H;
  p.step = 0.5;
  auto cam_at = [&](int i) {
    Camera c;
    double a = 2 * M_PI * i / views;
    c.eye = {2.2 * std::sin(a), 0.3, 2.2 * std::cos(a)};
    c.fov_y = 30;
    return c;
  };
  std::printf("{\"size\": [%d, %d], \"brick\": %d, \"init_ms\": %.1f, \"frames\": [\n", W, H, cfg.brick, init_ms);
  double warm_sum = 0, warm_cpu = 0;
  for (int round = 0; round < 2; ++round)
    for (int i = 0; i < views; ++i) {
      auto t0 = std::chrono::steady_clock::now();
      double c0 = cpu_ms();
      r->begin_frame(cam_at(i), tf, p);
      double first_ms = 0, raycast_ms = 0;
      uint64_t samples = 0, loaded = 0;
      int passes = 0;
      bool done = false;
      while (!done && passes < 100) {
        PassStats ps;
        done = r->pass(&ps);
        if (passes == 0)
          first_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        ++passes;
        raycast_ms += ps.raycast_ms;
        samples += ps.samples;
        loaded += ps.bricks_loaded;
      }
      (void)r->image();
      double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      double cpu = cpu_ms() - c0;
      if (round == 1) warm_sum += ms, warm_cpu += cpu;
      std::printf("  {\"round\": %d, \"view\": %d, \"passes\": %d, \"frame_ms\": %.1f, \"cpu_ms\": %.1f, "
                  "\"first_pass_ms\": %.1f, \"raycast_ms\": %.1f, \"samples\": %llu, \"bricks_loaded\": %llu}%s\n",
                  round, i, passes, ms, cpu, first_ms, raycast_ms, (unsigned long long)samples,
                  (unsigned long long)loaded, round == 1 && i == views - 1 ? "" : ",");
    }
  std::printf("], \"warm_mean_ms\": %.1f, \"warm_mean_cpu_ms\": %.1f}\n", warm_sum / views, warm_cpu / views);
}

// Scale: a virtual 8192^3 mandelbulb (512 GiB) at 1080p with a 512 MB pool. Runs passes for at
// most GRIDLEAP_BENCH_SECONDS (default 300) and prints the peak RSS.
TEST(VulkanBench, DISABLED_MandelbulbScale) {
  int W = 1920, H = 1080;
  if (const char* s = std::getenv("GRIDLEAP_BENCH_SIZE")) std::sscanf(s, "%dx%d", &W, &H);
  int size = env_int("GRIDLEAP_BENCH_MANDELBULB", 8192);
  double budget_ms = 1000.0 * env_int("GRIDLEAP_BENCH_SECONDS", 300);
  auto src = open_source("procedural:mandelbulb?size=" + std::to_string(size), 1ull << 30);
  RendererConfig cfg;
  cfg.brick = 32;
  cfg.pool_mb = 512;
  auto r = make_vulkan_renderer(src, cfg);
  TransferFunction tf;
  tf.colors = {{0, 0.9, 0.4, 0.2}, {1, 1.0, 1.0, 0.9}};
  tf.opacity = {{0, 0}, {0.3, 0}, {0.6, 0.4}, {1, 0.9}};
  FrameParams p;
  p.width = W;
  p.height = H;
  Camera c;
  c.eye = {0.9, 0.6, 1.6};
  c.fov_y = 30;
  auto t0 = std::chrono::steady_clock::now();
  r->begin_frame(c, tf, p);
  std::printf("{\"size\": %d, \"image\": [%d, %d], \"passes\": [\n", size, W, H);
  bool done = false;
  int passes = 0;
  double ms = 0;
  while (!done && ms < budget_ms) {
    PassStats ps;
    done = r->pass(&ps);
    ++passes;
    ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    std::printf("  {\"pass\": %d, \"at_ms\": %.0f, \"raycast_ms\": %.0f, \"io_ms\": %.0f, \"requested\": %llu, "
                "\"loaded\": %llu, \"evicted\": %llu, \"working_set_bricks\": %llu, \"peak_rss_mb\": %ld},\n",
                passes, ms, ps.raycast_ms, ps.io_ms, (unsigned long long)ps.bricks_requested,
                (unsigned long long)ps.bricks_loaded, (unsigned long long)ps.bricks_evicted,
                (unsigned long long)ps.working_set_bricks, ru.ru_maxrss / 1024);
    std::fflush(stdout);
  }
  std::printf("  {\"converged\": %s}]}\n", done ? "true" : "false");
}

}  // namespace
}  // namespace gridleap::test
