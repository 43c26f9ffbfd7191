// The empty radius of cells (and a test's oracle): for each cell of an n^3 grid, the Chebyshev
// distance to the nearest visible cell, capped; cells past the grid count as empty. A ray in a
// cell of radius r leaps the cube of cells within r - 1 of it (shaders/gridleap_shared.h).
#pragma once

#include <cstdint>
#include <vector>

namespace gridleap {

// visible: n^3 flags, x fastest. Returns n^3 radii: 0 for a visible cell, else the distance to
// the nearest visible one (at most cap; cap where none is).
std::vector<uint8_t> empty_radius(const std::vector<uint8_t>& visible, int n, uint8_t cap);

}  // namespace gridleap
