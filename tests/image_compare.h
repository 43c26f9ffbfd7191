#pragma once
// Comparing 8-bit RGB pictures of a volume over the pixels it covers: the black around a volume
// agrees trivially and would lift a whole-image PSNR by as much as it is large.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace gridleap::test {

struct CoveredPsnr {
  double db = 0;         // PSNR over the covered pixels (infinite when they agree exactly)
  double covered = 0;    // the fraction of pixels covered
};

// A pixel is covered when it is not the black background in either picture. Pictures of unequal
// size compare as 0 dB over nothing.
inline CoveredPsnr covered_psnr(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  CoveredPsnr r;
  if (a.size() != b.size() || a.empty() || a.size() % 3) return r;
  double se = 0;
  size_t n = 0;
  for (size_t i = 0; i < a.size(); i += 3) {
    if (!(a[i] | a[i + 1] | a[i + 2] | b[i] | b[i + 1] | b[i + 2])) continue;
    ++n;
    for (size_t c = 0; c < 3; ++c) {
      double d = double(a[i + c]) - double(b[i + c]);
      se += d * d;
    }
  }
  r.covered = double(n) / double(a.size() / 3);
  if (n == 0) return r;
  r.db = se == 0 ? std::numeric_limits<double>::infinity() : 10 * std::log10(255.0 * 255.0 * 3 * double(n) / se);
  return r;
}

inline std::string describe(const CoveredPsnr& p) {
  return std::to_string(p.db) + " dB over " + std::to_string(100 * p.covered) + " % of the pixels";
}

}  // namespace gridleap::test
