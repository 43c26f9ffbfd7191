#include "core/dtype.h"

#include "core/error.h"

namespace gridleap {

size_t dtype_size(DType t) {
  switch (t) {
    case DType::U8: return 1;
    case DType::U16: return 2;
    case DType::I16: return 2;
    case DType::F32: return 4;
  }
  GL_CHECK(false);
}

const char* dtype_name(DType t) {
  switch (t) {
    case DType::U8: return "uint8";
    case DType::U16: return "uint16";
    case DType::I16: return "int16";
    case DType::F32: return "float32";
  }
  GL_CHECK(false);
}

DType parse_dtype(std::string_view name, std::string_view what) {
  if (name == "uint8" || name == "u8") return DType::U8;
  if (name == "uint16" || name == "u16") return DType::U16;
  if (name == "int16" || name == "i16") return DType::I16;
  if (name == "float32" || name == "f32" || name == "float") return DType::F32;
  throw UsageError(std::string(what) + ": unknown dtype '" + std::string(name) +
                   "' (expected uint8, uint16, int16 or float32)");
}

}  // namespace gridleap
