#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace gridleap {

// Voxel types kept native on disk and in memory.
enum class DType : uint8_t { U8 = 0, U16 = 1, I16 = 2, F32 = 3 };

size_t dtype_size(DType t);
const char* dtype_name(DType t);  // "uint8", "uint16", "int16", "float32"
// Throws UsageError naming `what` (e.g. "--dtype") on an unknown name.
DType parse_dtype(std::string_view name, std::string_view what = "dtype");

// Reads voxel `i` of a native array as double.
inline double load_voxel(const void* data, DType t, size_t i) {
  switch (t) {
    case DType::U8: return static_cast<const uint8_t*>(data)[i];
    case DType::U16: return static_cast<const uint16_t*>(data)[i];
    case DType::I16: return static_cast<const int16_t*>(data)[i];
    case DType::F32: return static_cast<const float*>(data)[i];
  }
  return 0;
}

}  // namespace gridleap
