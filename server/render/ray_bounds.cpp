#include "render/ray_bounds.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "gridleap_shared.h"

namespace gridleap {

RayCamera ray_camera(const Camera& cam, int width, int height, double aspect) {
  CameraFrame cf = camera_frame(cam);
  RayCamera rc;
  rc.eye = cam.eye;
  rc.f = cf.f;
  rc.r = cf.r;
  rc.u = cf.u;
  rc.tan_half = std::tan(cam.fov_y * M_PI / 360.0);
  rc.view_h = cam.height;
  rc.aspect = aspect;
  rc.ortho = cam.projection == Projection::Orthographic;
  rc.width = width;
  rc.height = height;
  return rc;
}

TileBounds::TileBounds(const RayCamera& cam, int tile) : cam_(cam), tile_(tile) {
  GL_CHECK(tile > 0 && cam.width > 0 && cam.height > 0);
  tx_ = (cam.width + tile - 1) / tile;
  ty_ = (cam.height + tile - 1) / tile;
  lo_.assign(size_t(tx_) * size_t(ty_), std::numeric_limits<double>::infinity());
  hi_.assign(lo_.size(), -std::numeric_limits<double>::infinity());
}

TileBounds::Projected TileBounds::project(const glm::dvec3& p) const {
  const RayCamera& c = cam_;
  glm::dvec3 v = p - c.eye;
  double z = glm::dot(v, c.f), x = glm::dot(v, c.r), y = glm::dot(v, c.u);
  Projected q;
  if (c.ortho) {
    q.t = z;
    q.x = x / (c.aspect * 0.5 * c.view_h);
    q.y = y / (0.5 * c.view_h);
    q.in_front = true;
  } else {
    q.t = glm::length(v);
    // At or behind the eye a point's image is not where rays through it start.
    q.in_front = z > 1e-9;
    if (q.in_front) {
      q.x = x / (z * c.aspect * c.tan_half);
      q.y = y / (z * c.tan_half);
    }
  }
  return q;
}

double TileBounds::nearest(const glm::dvec3& lo, const glm::dvec3& hi) const {
  if (cam_.ortho) return -std::numeric_limits<double>::infinity();
  return glm::length(glm::clamp(cam_.eye, lo, hi) - cam_.eye);
}

TileBounds::Footprint TileBounds::footprint(const Projected* pts, int n, double t_lo, double t_from, double t_to) const {
  Footprint fp;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin, tmin = xmin,
         tmax = -xmin;
  bool whole = false;
  for (int i = 0; i < n; ++i) {
    const Projected& q = pts[i];
    tmin = std::min(tmin, q.t);
    tmax = std::max(tmax, q.t);
    // A body reaching behind the eye: its image is not the hull of its points' images.
    if (!q.in_front) {
      whole = true;
      continue;
    }
    xmin = std::min(xmin, q.x);
    xmax = std::max(xmax, q.x);
    ymin = std::min(ymin, q.y);
    ymax = std::max(ymax, q.y);
  }
  // Orthographic t is linear: its smallest over a box is at a corner.
  fp.t_lo = std::max(cam_.ortho ? tmin : t_lo, t_from);
  fp.t_hi = std::min(tmax, t_to);
  if (fp.t_hi < fp.t_lo) return fp;
  const int W = cam_.width, H = cam_.height;
  int px0 = 0, px1 = W - 1, py0 = 0, py1 = H - 1;
  if (!whole) {
    // Pixel centres: x = 2 (px + 0.5) / W - 1, y = 1 - 2 (py + 0.5) / H; one pixel to spare
    // for rounding.
    double fx0 = (xmin + 1) * 0.5 * W - 0.5, fx1 = (xmax + 1) * 0.5 * W - 0.5;
    double fy0 = (1 - ymax) * 0.5 * H - 0.5, fy1 = (1 - ymin) * 0.5 * H - 0.5;
    if (fx1 < -1 || fx0 > W || fy1 < -1 || fy0 > H) {
      fp.t_hi = -1;
      fp.t_lo = 0;
      return fp;
    }
    px0 = std::max(0, int(std::floor(fx0)) - 1);
    px1 = std::min(W - 1, int(std::ceil(fx1)) + 1);
    py0 = std::max(0, int(std::floor(fy0)) - 1);
    py1 = std::min(H - 1, int(std::ceil(fy1)) + 1);
  }
  fp.x0 = px0 / tile_;
  fp.x1 = px1 / tile_;
  fp.y0 = py0 / tile_;
  fp.y1 = py1 / tile_;
  return fp;
}

TileBounds::Footprint TileBounds::measure(const glm::dvec3& lo, const glm::dvec3& hi, double t_from,
                                          double t_to) const {
  Projected q[8];
  for (int i = 0; i < 8; ++i)
    q[i] = project(glm::dvec3((i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z));
  return footprint(q, 8, nearest(lo, hi), t_from, t_to);
}

void TileBounds::add(const Footprint& fp) {
  if (fp.empty()) return;
  for (int y = fp.y0; y <= fp.y1; ++y) {
    size_t row = size_t(y) * size_t(tx_);
    for (int x = fp.x0; x <= fp.x1; ++x) {
      lo_[row + size_t(x)] = std::min(lo_[row + size_t(x)], fp.t_lo);
      hi_[row + size_t(x)] = std::max(hi_[row + size_t(x)], fp.t_hi);
    }
  }
}

void TileBounds::add_all(double t_lo, double t_hi) {
  Footprint fp;
  fp.x0 = fp.y0 = 0;
  fp.x1 = tx_ - 1;
  fp.y1 = ty_ - 1;
  fp.t_lo = t_lo;
  fp.t_hi = t_hi;
  add(fp);
}

std::vector<float> TileBounds::ranges(double margin) const {
  std::vector<float> out(2 * lo_.size());
  for (size_t i = 0; i < lo_.size(); ++i) {
    if (lo_[i] > hi_[i]) {
      out[2 * i] = FLT_MAX;
      out[2 * i + 1] = -FLT_MAX;
    } else {
      out[2 * i] = float(std::max(lo_[i] - margin, -double(FLT_MAX)));
      out[2 * i + 1] = float(std::min(hi_[i] + margin, double(FLT_MAX)));
    }
  }
  return out;
}

namespace {

TileBounds::Footprint clip(TileBounds::Footprint fp, double a, double z) {
  fp.t_lo = std::max(fp.t_lo, a);
  fp.t_hi = std::min(fp.t_hi, z);
  return fp;
}

struct Visitor {
  TileBounds& tb;
  const VisibleScene& sc;
  std::vector<double> finer_hi;  // per level: the farthest t at which rays sample a finer level
  long visited = 0;
  std::vector<uint8_t> vis;
  std::vector<TileBounds::Projected> grid;

  // Voxel-edge coordinates x of level L (0 .. dims) to world.
  glm::dvec3 world(int L, const glm::dvec3& x) const {
    const Dims3& n = sc.layout->level(L).dims;
    glm::dvec3 u(x.x / double(n[0]), x.y / double(n[1]), x.z / double(n[2]));
    return u * 2.0 * sc.half - sc.half;
  }

  // Adds what brick bk of level L holds at level L; returns whether finer levels matter inside it
  // (rays sample one nearer than where it lies), with its footprint for those in *finer.
  bool visit(int L, const Dims3& bk, TileBounds::Footprint* finer) {
    ++visited;
    const LevelLayout& l = sc.layout->level(L);
    const double b = sc.layout->brick();
    glm::dvec3 vlo(bk[0] * b, bk[1] * b, bk[2] * b);
    glm::dvec3 vhi(std::min(double(bk[0] + 1) * b, double(l.dims[0])), std::min(double(bk[1] + 1) * b, double(l.dims[1])),
                   std::min(double(bk[2] + 1) * b, double(l.dims[2])));
    TileBounds::Footprint all = tb.measure(world(L, vlo), world(L, vhi), 0.0, std::numeric_limits<double>::infinity());
    if (all.empty()) return false;  // no ray meets the brick, nor anything inside it
    uint32_t w = sc.pages[sc.layout->index(L, bk)];
    uint32_t flag = w & gpu::PT_FLAG_MASK;
    const auto& lt = sc.level_t[size_t(L)];
    TileBounds::Footprint here = clip(all, lt[0], lt[1]);
    if (!here.empty()) {
      if (flag == gpu::PT_MISSING) {
        tb.add(here);
      } else if (flag == gpu::PT_RESIDENT) {
        if (here.tiles() >= sc.refine_tiles && sc.cells)
          add_cells(L, w & gpu::PT_SLOT_MASK, vlo, vhi, lt);
        else
          tb.add(here);
      }
    }
    if (L == 0 || flag == gpu::PT_EMPTY_TREE || all.t_lo > finer_hi[size_t(L)]) return false;
    *finer = clip(all, 0.0, finer_hi[size_t(L)]);
    return true;
  }

  // The bricks of level L - 1 whose region meets brick bk's of level L (levels are not exactly
  // nested where a dimension is odd), as page indices.
  void children(int L, const Dims3& bk, std::vector<uint32_t>& out) const {
    const LevelLayout& l = sc.layout->level(L);
    const LevelLayout& f = sc.layout->level(L - 1);
    int64_t c0[3], c1[3];
    for (int a = 0; a < 3; ++a) {
      int64_t n = l.dims[a], nf = f.dims[a], bb = sc.layout->brick();
      int64_t hi = std::min((bk[a] + 1) * bb, n);
      c0[a] = std::min<int64_t>((bk[a] * bb * nf) / (n * bb), f.grid[a] - 1);
      c1[a] = std::min<int64_t>((hi * nf + n * bb - 1) / (n * bb) - 1, f.grid[a] - 1);
    }
    for (int64_t z = c0[2]; z <= c1[2]; ++z)
      for (int64_t y = c0[1]; y <= c1[1]; ++y)
        for (int64_t x = c0[0]; x <= c1[0]; ++x) out.push_back(sc.layout->index(L - 1, {x, y, z}));
  }

  void add_cells(int L, uint32_t slot, const glm::dvec3& vlo, const glm::dvec3& vhi, const std::array<double, 2>& lt) {
    const int n = sc.cells_per_axis, g = n + 1;
    vis.assign(size_t(n) * n * n, 1);
    sc.cells(slot, vis);
    const double c = sc.cell;
    // The images of the cell corners, once per brick.
    grid.resize(size_t(g) * g * g);
    for (int z = 0; z < g; ++z)
      for (int y = 0; y < g; ++y)
        for (int x = 0; x < g; ++x)
          grid[size_t(x + g * (y + g * z))] = tb.project(world(L, glm::min(vlo + glm::dvec3(x, y, z) * c, vhi)));
    TileBounds::Projected q[8];
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n;) {
          if (!vis[size_t(x + n * (y + n * z))]) {
            ++x;
            continue;
          }
          // A run of visible cells along x makes one box (far fewer tiles to update than one
          // per cell, and hardly looser).
          int xe = x;
          while (xe + 1 < n && vis[size_t(xe + 1 + n * (y + n * z))]) ++xe;
          // A sample belongs to the cell its clamped position falls in: up to half a voxel past
          // the cell's faces (edge cells reach the brick's faces). The cells with a voxel to
          // spare past their far faces give the nearest t; their image lies inside that of the
          // box one cell longer along each axis, whose corners are grid points.
          glm::dvec3 lo = vlo + glm::dvec3(x, y, z) * c;
          glm::dvec3 hi = glm::min(vlo + glm::dvec3(xe + 1, y + 1, z + 1) * c + 1.0, vhi);
          int x1 = std::min(xe + 2, n), y1 = std::min(y + 2, n), z1 = std::min(z + 2, n);
          for (int i = 0; i < 8; ++i)
            q[i] = grid[size_t(((i & 1) ? x1 : x) + g * (((i & 2) ? y1 : y) + g * ((i & 4) ? z1 : z)))];
          tb.add(tb.footprint(q, 8, tb.nearest(world(L, lo), world(L, hi)), lt[0], lt[1]));
          x = xe + 1;
        }
  }
};

}  // namespace

long add_visible(TileBounds& tb, const VisibleScene& sc) {
  const int nl = sc.layout->levels();
  GL_CHECK(int(sc.level_t.size()) == nl);
  Visitor v{tb, sc, std::vector<double>(size_t(nl), -std::numeric_limits<double>::infinity()), 0, {}, {}};
  for (int L = 1; L < nl; ++L) {
    const auto& p = sc.level_t[size_t(L - 1)];
    v.finer_hi[size_t(L)] = std::max(v.finer_hi[size_t(L - 1)], p[0] <= p[1] ? p[1] : -std::numeric_limits<double>::infinity());
  }
  // Level by level from the coarsest, each brick once (a brick of a finer level may lie under
  // two coarser ones).
  std::vector<uint32_t> cur, next;
  const LevelLayout& top = sc.layout->level(nl - 1);
  for (int64_t i = 0; i < top.grid[0] * top.grid[1] * top.grid[2]; ++i) cur.push_back(uint32_t(top.offset + uint64_t(i)));
  for (int L = nl - 1; L >= 0 && !cur.empty(); --L) {
    next.clear();
    bool refine = true;
    for (uint32_t idx : cur) {
      int Ld;
      Dims3 bk;
      GL_CHECK(sc.layout->decode(idx, &Ld, &bk) && Ld == L);
      TileBounds::Footprint finer;
      if (!v.visit(L, bk, &finer)) continue;
      // Out of budget: the whole brick stands for what finer levels hold inside it.
      if (!refine || v.visited + long(next.size()) >= sc.node_budget) {
        refine = false;
        tb.add(finer);
      } else {
        v.children(L, bk, next);
      }
    }
    std::sort(next.begin(), next.end());
    next.erase(std::unique(next.begin(), next.end()), next.end());
    cur.swap(next);
  }
  return v.visited;
}

}  // namespace gridleap
