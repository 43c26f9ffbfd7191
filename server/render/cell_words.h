#pragma once
// The words a pool slot's cells get in the cells buffer (BIND_CELLS; layout in
// shaders/gridleap_shared.h), under a session's TF and mode: for emission-absorption, iso and
// slices each CELL^3 cell's empty radius (0 visible, else the Chebyshev distance to the nearest
// visible cell); for MIP and MinIP each cell's extreme, quantised conservatively to steps of the
// slot's span of extremes (its last word). And the way back, as the shader reads them: which
// cells a ray may meet. CPU-only (tests need no GPU).
#include <array>
#include <cstdint>
#include <vector>

#include "render/frame_renderer.h"
#include "render/classify.h"

namespace gridleap {

class CellWords {
 public:
  // brick: the render brick edge b (a multiple of CELL); value_range: the source's, over which
  // cells' ranges are quantised to 16 bits (brick_data.h cell_ranges).
  CellWords(int brick, std::array<double, 2> value_range);

  int per_axis() const { return cb_; }        // cells per brick axis, b / CELL
  size_t cells() const { return ncells_; }    // per slot
  size_t words() const { return cwords_; }    // per slot: the cells' bits and the span word
  double q_min() const { return q_min_; }      // q = (value - q_min) * q_scale
  double q_scale() const { return q_scale_; }

  // Writes w[0, words()) for a slot whose cells have the quantised ranges cells_q
  // (kCellRangeValues per cell), under cls in mode (Mode::Dvr for slices). Without a TF
  // (cls null) every cell is visible: all words 0.
  void write(const uint16_t* cells_q, const Classify* cls, Mode mode, uint32_t* w) const;
  // Per cell of a slot's words w, whether a ray of a frame in `mode` may meet it (vis: cells()).
  void visible(const uint32_t* w, Mode mode, std::vector<uint8_t>& vis) const;

 private:
  void write_extremes(const uint16_t* cells_q, const Classify& cls, bool mip, uint32_t* w) const;

  int cb_ = 8;
  size_t ncells_ = 512, cwords_ = 16;
  double q_min_ = 0, q_scale_ = 0;
};

}  // namespace gridleap
