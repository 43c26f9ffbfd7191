// Where each ray can meet anything visible, bounded per screen tile before a frame's first pass:
// the boxes that may hold visible data (bricks still missing, the visible cells of resident
// bricks, at the levels the frame samples) are projected on the CPU, and each tile keeps the
// nearest and farthest ray parameter t at which a ray of the tile can meet one of them. A ray
// then starts at the first sample past its tile's start and stops at its end; everything it skips
// lies in empty bricks or empty cells, which it would have leapt over sample by sample (proxy
// geometry for empty-space skipping, as GPU raycasters rasterise bounding boxes; here it spares
// CPU drivers the leaps, which cost them as much as samples: `git show c7eea3b:docs/bench/render.md`).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <utility>
#include <vector>

#include "core/camera.h"
#include "render/page_table.h"

namespace gridleap {

// The rays of the raycast shader (shaders/raycast_body.glsl, main): through the pixel centres of
// a width x height raster; t is world distance along the unit direction (perspective) or along f
// from the pixel's point on the view plane (orthographic).
struct RayCamera {
  glm::dvec3 eye{0}, f{0, 0, -1}, r{1, 0, 0}, u{0, 1, 0};
  double tan_half = 0;    // perspective: tan(fov_y / 2)
  double view_h = 1;      // orthographic: world height of the view
  double aspect = 1;      // the frame's W / H (a preview raster keeps the frame's)
  bool ortho = false;
  int width = 1, height = 1;
};
RayCamera ray_camera(const Camera& cam, int width, int height, double aspect);

class TileBounds {
 public:
  TileBounds(const RayCamera& cam, int tile);
  int tile() const { return tile_; }
  int tiles_x() const { return tx_; }
  int tiles_y() const { return ty_; }

  // The part of a world-space box a ray can meet within [t_from, t_to]: its tiles (inclusive
  // ranges) and t range. Conservative: every ray of a tile outside the rectangle misses the box,
  // and every ray that meets it does so within [t_lo, t_hi]. empty() when nothing is left.
  struct Footprint {
    int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
    double t_lo = 0, t_hi = -1;
    bool empty() const { return x1 < x0 || y1 < y0 || t_hi < t_lo; }
    long tiles() const { return empty() ? 0 : long(x1 - x0 + 1) * (y1 - y0 + 1); }
  };
  Footprint measure(const glm::dvec3& lo, const glm::dvec3& hi, double t_from, double t_to) const;
  // A point's image and its t (distance from the eye, or depth along f when orthographic).
  struct Projected {
    double x = 0, y = 0, t = 0;  // x, y: the model's normalised screen coordinates
    bool in_front = false;       // perspective: ahead of the eye, so that x, y mean something
  };
  Projected project(const glm::dvec3& p) const;
  // The footprint of a convex body given the images of points whose hull holds it, the nearest
  // t of the body (t_lo), the range [t_from, t_to] that matters; its farthest t is the largest
  // of the points'.
  Footprint footprint(const Projected* pts, int n, double t_lo, double t_from, double t_to) const;
  // Perspective: the distance from the eye to the box; orthographic: -inf (the caller takes the
  // smallest t of its corners).
  double nearest(const glm::dvec3& lo, const glm::dvec3& hi) const;
  void add(const Footprint& fp);
  void add_box(const glm::dvec3& lo, const glm::dvec3& hi, double t_from, double t_to) { add(measure(lo, hi, t_from, t_to)); }
  // Every ray may meet something anywhere in [t_lo, t_hi].
  void add_all(double t_lo, double t_hi);

  // Two floats per tile, rows of tiles_x: the start and end widened by margin, or (+max, -max)
  // where no ray of the tile meets anything.
  std::vector<float> ranges(double margin) const;
  // The same unwidened, for tests: (start, end) of tile (x, y); start > end where nothing.
  std::pair<double, double> range(int x, int y) const {
    size_t i = size_t(y) * size_t(tx_) + size_t(x);
    return {lo_[i], hi_[i]};
  }

 private:
  RayCamera cam_;
  int tile_ = 8, tx_ = 1, ty_ = 1;
  std::vector<double> lo_, hi_;
};

// What add_visible reads of the renderer's state.
struct VisibleScene {
  const PageLayout* layout = nullptr;
  const uint32_t* pages = nullptr;  // page-table words (shaders/gridleap_shared.h)
  glm::dvec3 half{0.5};             // half the world box: texture u maps to u * 2 half - half
  // Per level, the t interval where rays sample it (lo > hi: never), as the shader's level_at.
  std::vector<std::array<double, 2>> level_t;
  // Fills the visibility (non-zero: visible) of the cells (x fastest) of the brick in a pool slot.
  std::function<void(uint32_t slot, std::vector<uint8_t>& visible)> cells;
  int cells_per_axis = 8;  // brick edge / CELL
  int cell = 4;            // voxels per cell edge
  long node_budget = 1 << 16;  // bricks visited before the rest is added unrefined
  long refine_tiles = 64;      // resident bricks covering at least this many tiles are added cell by cell
};
// Adds every box that may hold visible data: bricks of the levels rays sample, visited from the
// coarsest level down where rays sample finer ones; missing bricks whole, resident ones by
// their visible cells (inflated by the half voxel a sample's clamp can move it), empty ones not.
// Returns the bricks visited.
long add_visible(TileBounds& tb, const VisibleScene& scene);

}  // namespace gridleap
