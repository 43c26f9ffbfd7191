#pragma once
// The body of the reader harnesses: the input is one file of the format, opened through
// open_volume (the importer's entry point) and read to the end.
#include "fuzz_util.h"

namespace gridleap::fuzz {

inline int fuzz_reader_file(const std::string& name, const uint8_t* data, size_t n) {
  clear_scratch();
  std::string path = write_scratch(name, data, n);
  expect_errors_only([&] {
    auto r = open_volume(path, RawOptions{});
    read_volume(*r);
  });
  return 0;
}

}  // namespace gridleap::fuzz
