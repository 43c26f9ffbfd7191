#pragma once
// Shared by the store tests: an in-memory VolumeReader, test volumes and a naive level builder
// that is independent of the importer's streaming cascade.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/levels.h"
#include "store/volume_reader.h"

namespace gltest {

using namespace gridleap;

// A volume held in memory: raw bytes, x fastest.
struct Vol {
  Dims3 dims{};
  DType dtype = DType::U8;
  std::vector<uint8_t> data;
  size_t vs() const { return dtype_size(dtype); }
  size_t count() const { return size_t(dims[0] * dims[1] * dims[2]); }
  double at(int64_t x, int64_t y, int64_t z) const {
    return load_voxel(data.data(), dtype, size_t((z * dims[1] + y) * dims[0] + x));
  }
};

inline void store_value(Vol& v, size_t i, double x) {
  switch (v.dtype) {
    case DType::U8: reinterpret_cast<uint8_t*>(v.data.data())[i] = uint8_t(x); break;
    case DType::U16: reinterpret_cast<uint16_t*>(v.data.data())[i] = uint16_t(x); break;
    case DType::I16: reinterpret_cast<int16_t*>(v.data.data())[i] = int16_t(x); break;
    case DType::F32: reinterpret_cast<float*>(v.data.data())[i] = float(x); break;
  }
}

// Random values over the dtype's whole range, so rounding and sign matter.
inline Vol random_volume(DType t, Dims3 dims, unsigned seed) {
  Vol v;
  v.dims = dims;
  v.dtype = t;
  v.data.resize(v.count() * v.vs());
  std::mt19937 rng(seed);
  for (size_t i = 0; i < v.count(); ++i) {
    double x = 0;
    switch (t) {
      case DType::U8: x = double(rng() % 256); break;
      case DType::U16: x = double(rng() % 65536); break;
      case DType::I16: x = double(int(rng() % 65536) - 32768); break;
      case DType::F32: x = std::ldexp(double(int(rng() % 2000001) - 1000000), -10); break;
    }
    store_value(v, i, x);
  }
  return v;
}

// Level L+1 from level L by the model's definition, one coarse voxel at a time.
inline Vol naive_down(const Vol& f, const LevelDesc& next) {
  Vol c;
  c.dims = next.dims;
  c.dtype = f.dtype;
  c.data.resize(c.count() * c.vs());
  for (int64_t K = 0; K < c.dims[2]; ++K)
    for (int64_t J = 0; J < c.dims[1]; ++J)
      for (int64_t I = 0; I < c.dims[0]; ++I) {
        double sum = 0;
        int n = 0;
        int64_t C[3] = {I, J, K};
        int64_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
          lo[a] = next.halved[a] ? 2 * C[a] : C[a];
          hi[a] = next.halved[a] ? std::min(2 * C[a] + 2, f.dims[a]) : C[a] + 1;
        }
        for (int64_t z = lo[2]; z < hi[2]; ++z)
          for (int64_t y = lo[1]; y < hi[1]; ++y)
            for (int64_t x = lo[0]; x < hi[0]; ++x) {
              sum += f.at(x, y, z);
              ++n;
            }
        double mean = sum / n;
        store_value(c, size_t((K * c.dims[1] + J) * c.dims[0] + I),
                    f.dtype == DType::F32 ? mean : std::floor(mean + 0.5));
      }
  return c;
}

inline std::vector<Vol> naive_levels(const Vol& v, const std::array<double, 3>& spacing, int64_t brick) {
  auto lv = compute_levels(v.dims, spacing, brick);
  std::vector<Vol> out{v};
  for (size_t L = 1; L < lv.size(); ++L) out.push_back(naive_down(out.back(), lv[L]));
  return out;
}

class MemReader : public VolumeReader {
 public:
  MemReader(const Vol& v, std::array<double, 3> spacing = {1, 1, 1}) : v_(v) {
    info_.dims = v.dims;
    info_.dtype = v.dtype;
    info_.spacing = spacing;
    info_.metadata = {{"source", "test"}};
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override {
    size_t slice = size_t(v_.dims[0] * v_.dims[1]) * v_.vs();
    std::memcpy(out, v_.data.data() + size_t(z0) * slice, size_t(n) * slice);
  }

 private:
  const Vol& v_;
  VolumeInfo info_;
};

// A fresh directory removed at the end of the test.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::string t = (std::filesystem::temp_directory_path() / "gridleap-test-XXXXXX").string();
    GL_CHECK(mkdtemp(t.data()) != nullptr);
    path = t;
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

}  // namespace gltest
