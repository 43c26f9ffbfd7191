// Tile ranges against rays traced one by one: every ray of a tile must meet every box, and every
// possibly visible place of a page table, within its tile's range, or a frame's first pass would
// skip something it has to sample. Rays come from core's camera_ray (the reference renderer's),
// not from the code under test.
#include "render/ray_bounds.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/levels.h"
#include "gridleap_shared.h"

using namespace gridleap;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Where the ray meets the box (slabs), t clamped to >= 0; false when it misses.
bool slab(const Ray& r, const glm::dvec3& lo, const glm::dvec3& hi, double* te, double* tx) {
  double a = 0, b = kInf;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(r.dir[i]) < 1e-15) {
      if (r.origin[i] < lo[i] || r.origin[i] > hi[i]) return false;
      continue;
    }
    double t0 = (lo[i] - r.origin[i]) / r.dir[i], t1 = (hi[i] - r.origin[i]) / r.dir[i];
    a = std::max(a, std::min(t0, t1));
    b = std::min(b, std::max(t0, t1));
  }
  *te = a;
  *tx = b;
  return a <= b;
}

Camera random_camera(std::mt19937& rng, bool ortho) {
  std::uniform_real_distribution<double> u(-1, 1);
  Camera c;
  glm::dvec3 dir;
  do dir = {u(rng), u(rng), u(rng)};
  while (glm::length(dir) < 0.2);
  c.eye = glm::normalize(dir) * (1.2 + 1.5 * (u(rng) + 1));
  c.target = {0.2 * u(rng), 0.2 * u(rng), 0.2 * u(rng)};
  c.up = {0, 1, 0};
  if (glm::length(glm::cross(glm::normalize(c.target - c.eye), c.up)) < 0.1) c.up = {1, 0, 0};
  c.fov_y = 20 + 30 * (u(rng) + 1);
  if (ortho) {
    c.projection = Projection::Orthographic;
    c.height = 1.0 + 0.5 * (u(rng) + 1);
  }
  return c;
}

TEST(TileBounds, EveryRayMeetsEveryBoxWithinItsTilesRange) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.6, 0.6), s(0.01, 0.3);
  const int W = 61, H = 37;
  long hits = 0, empty_tiles = 0, tiles = 0;
  for (int trial = 0; trial < 24; ++trial) {
    bool ortho = trial % 3 == 2;
    Camera cam = random_camera(rng, ortho);
    // Some cameras sit inside the boxes' region: boxes behind or around the eye.
    if (trial % 4 == 3) cam.eye *= 0.3;
    RayCamera rc = ray_camera(cam, W, H, double(W) / H);
    for (int tile : {1, 4, 8}) {
      TileBounds tb(rc, tile);
      std::vector<std::array<glm::dvec3, 2>> boxes;
      std::vector<std::array<double, 2>> clips;
      for (int i = 0; i < 6; ++i) {
        glm::dvec3 c(u(rng), u(rng), u(rng)), h(s(rng), s(rng), s(rng));
        // One box beside the eye, reaching behind it: its corners do not all project.
        if (i == 0 && trial % 2) c = cam.eye + glm::dvec3(s(rng), 0, s(rng)) * 0.5;
        boxes.push_back({c - h, c + h});
        double a = i % 2 ? 0.0 : 1.0 + u(rng), z = i % 3 ? kInf : 2.5 + u(rng);
        clips.push_back({a, z});
        tb.add_box(c - h, c + h, a, z);
      }
      CameraFrame cf = camera_frame(cam);
      for (int py = 0; py < H; ++py)
        for (int px = 0; px < W; ++px) {
          Ray r = camera_ray(cam, cf, px, py, W, H);
          auto [lo, hi] = tb.range(px / tile, py / tile);
          for (size_t i = 0; i < boxes.size(); ++i) {
            double te, tx;
            if (!slab(r, boxes[i][0], boxes[i][1], &te, &tx)) continue;
            te = std::max(te, clips[i][0]);
            tx = std::min(tx, clips[i][1]);
            if (te > tx) continue;
            ++hits;
            ASSERT_LE(lo, te + 1e-9) << "trial " << trial << " tile " << tile << " pixel " << px << "," << py;
            ASSERT_GE(hi, tx - 1e-9) << "trial " << trial << " tile " << tile << " pixel " << px << "," << py;
          }
        }
      for (int y = 0; y < tb.tiles_y(); ++y)
        for (int x = 0; x < tb.tiles_x(); ++x) {
          ++tiles;
          auto [lo, hi] = tb.range(x, y);
          empty_tiles += lo > hi;
        }
    }
  }
  EXPECT_GT(hits, 10000);
  // Bounds that cover everything would pass the checks above: they must also leave tiles out.
  EXPECT_GT(empty_tiles, tiles / 10);
}

// A box that reaches behind the eye: its corners there project to the wrong side, and its image
// runs off the screen on the side of the corners in front.
TEST(TileBounds, BoxesReachingBehindTheEyeCoverTheirWholeImage) {
  Camera cam;
  cam.eye = {0, 0, 0};
  cam.target = {0, 0, -1};
  cam.up = {0, 1, 0};
  cam.fov_y = 60;
  const int W = 40, H = 30;
  for (bool ortho : {false, true}) {
    if (ortho) {
      cam.projection = Projection::Orthographic;
      cam.height = 2;
    }
    TileBounds tb(ray_camera(cam, W, H, double(W) / H), 1);
    glm::dvec3 lo(0.2, -0.1, -1.0), hi(0.3, 0.1, 0.5);
    tb.add_box(lo, hi, 0.0, kInf);
    CameraFrame cf = camera_frame(cam);
    long hits = 0;
    for (int py = 0; py < H; ++py)
      for (int px = 0; px < W; ++px) {
        Ray r = camera_ray(cam, cf, px, py, W, H);
        double te, tx;
        if (!slab(r, lo, hi, &te, &tx)) continue;
        ++hits;
        auto [a, z] = tb.range(px, py);
        EXPECT_LE(a, te + 1e-9) << px << "," << py;
        EXPECT_GE(z, tx - 1e-9) << px << "," << py;
      }
    EXPECT_GT(hits, ortho ? 2 : 10);
  }
}

// The shader's rules, written out again: the level a sample at depth t uses, the brick and cell
// it falls in, and whether anything there may be visible (a missing brick, or a visible cell of
// a resident one).
struct Scene {
  PageLayout layout;
  std::vector<uint32_t> pages;
  std::vector<std::vector<uint8_t>> cells;  // per slot, cb^3 flags
  glm::dvec3 half;
  std::vector<std::array<double, 2>> level_t;
  int cb = 0;
};

bool may_be_visible(const Scene& s, const glm::dvec3& world, double t) {
  glm::dvec3 uvw = (world + s.half) / (2.0 * s.half);
  if (glm::any(glm::lessThan(uvw, glm::dvec3(0))) || glm::any(glm::greaterThan(uvw, glm::dvec3(1)))) return false;
  const int b = s.layout.brick();
  for (int L = 0; L < s.layout.levels(); ++L) {
    if (t < s.level_t[size_t(L)][0] || t > s.level_t[size_t(L)][1]) continue;
    const LevelLayout& l = s.layout.level(L);
    Dims3 bk;
    glm::dvec3 local;
    for (int a = 0; a < 3; ++a) {
      double n = double(l.dims[a]);
      bk[a] = std::clamp<int64_t>(int64_t(std::floor(uvw[a] * n / b)), 0, l.grid[a] - 1);
      double c = std::clamp(uvw[a] * n - 0.5, 0.0, n - 1);
      local[a] = std::clamp(c - double(bk[a] * b), -0.5, b - 0.5);
    }
    uint32_t w = s.pages[s.layout.index(L, bk)];
    uint32_t f = w & gpu::PT_FLAG_MASK;
    if (f == gpu::PT_MISSING) return true;
    if (f != gpu::PT_RESIDENT) continue;
    int ci[3];
    for (int a = 0; a < 3; ++a) ci[a] = std::min(int(std::max(local[a], 0.0) / gpu::CELL), s.cb - 1);
    if (s.cells[w & gpu::PT_SLOT_MASK][size_t(ci[0] + s.cb * (ci[1] + s.cb * ci[2]))]) return true;
  }
  return false;
}

TEST(TileBounds, PageTableRaysMeetNothingVisibleOutsideTheirRange) {
  std::mt19937 rng(5);
  const int b = 16;
  const Dims3 dims{75, 52, 41};  // odd sizes: coarser levels are not exactly nested
  auto levels = compute_levels(dims, {1.0, 1.0, 1.2}, b);
  ASSERT_GE(levels.size(), 3u);
  const int W = 48, H = 40;
  long visible_points = 0;
  for (int trial = 0; trial < 12; ++trial) {
    Scene s;
    s.layout = PageLayout(levels, b);
    s.cb = b / int(gpu::CELL);
    s.half = glm::dvec3(75, 52, 41 * 1.2) / (2.0 * 75);
    // Sparse, so that the ranges are tight enough for a box too small to show.
    std::uniform_int_distribution<int> kind(0, 99);
    std::bernoulli_distribution cell_on(0.04);
    s.pages.resize(s.layout.total());
    for (auto& w : s.pages) {
      int k = kind(rng);
      if (k < 2) {
        w = gpu::PT_MISSING;
      } else if (k < 70) {
        w = gpu::PT_EMPTY;
      } else {
        w = gpu::PT_RESIDENT | uint32_t(s.cells.size());
        std::vector<uint8_t> c(size_t(s.cb) * s.cb * s.cb);
        for (auto& v : c) v = cell_on(rng);
        s.cells.push_back(c);
      }
    }
    bool ortho = trial % 4 == 3;
    Camera cam = random_camera(rng, ortho);
    int nl = s.layout.levels();
    s.level_t.assign(size_t(nl), {1.0, 0.0});
    if (trial % 3 == 0) {
      s.level_t[0] = {0.0, kInf};  // full resolution
    } else if (ortho) {
      s.level_t[size_t(trial % nl)] = {0.0, kInf};
    } else {
      double d = glm::length(cam.eye);
      for (int L = 0; L < nl; ++L)
        s.level_t[size_t(L)] = {L == 0 ? 0.0 : d * (0.6 + 0.25 * L), L == nl - 1 ? kInf : d * (0.6 + 0.25 * (L + 1))};
    }
    for (long budget : {1L << 16, 5L}) {
      for (long refine : {1L, 1L << 20}) {
      for (int tile : {1, 8}) {
        TileBounds tb(ray_camera(cam, W, H, double(W) / H), tile);
        VisibleScene vs;
        vs.layout = &s.layout;
        vs.pages = s.pages.data();
        vs.half = s.half;
        vs.level_t = s.level_t;
        vs.cells = [&](uint32_t slot, std::vector<uint8_t>& vis) { vis = s.cells[slot]; };
        vs.cells_per_axis = s.cb;
        vs.cell = int(gpu::CELL);
        vs.node_budget = budget;
        vs.refine_tiles = refine;
        add_visible(tb, vs);
        CameraFrame cf = camera_frame(cam);
        for (int py = 0; py < H; py += 2)
          for (int px = 0; px < W; px += 2) {
            Ray r = camera_ray(cam, cf, px, py, W, H);
            double te, tx;
            if (!slab(r, -s.half, s.half, &te, &tx)) continue;
            auto [lo, hi] = tb.range(px / tile, py / tile);
            const double dt = 0.2 / 75;  // a fifth of a voxel
            for (double t = te; t <= tx; t += dt) {
              if (!may_be_visible(s, r.origin + t * r.dir, t)) continue;
              ++visible_points;
              ASSERT_LE(lo, t + 1e-9) << "trial " << trial << " pixel " << px << "," << py << " t " << t;
              ASSERT_GE(hi, t - 1e-9) << "trial " << trial << " pixel " << px << "," << py << " t " << t;
            }
          }
      }
      }
    }
  }
  EXPECT_GT(visible_points, 10000);
}

}  // namespace
