// TIFF: the first byte chooses a multi-page file, or a folder of single-page files (the rest of
// the input written as two pages, then a third page that is the input cut in half, so the pages
// can disagree).
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap::fuzz;
  if (n < 1) return 0;
  clear_scratch();
  bool folder = data[0] & 1;
  ++data, --n;
  std::string path;
  if (!folder) {
    path = write_scratch("input.tif", data, n);
  } else {
    std::filesystem::create_directories(scratch_dir() / "stack");
    write_scratch("stack/z000.tif", data, n);
    write_scratch("stack/z001.tif", data, n);
    if (data[-1] & 2) write_scratch("stack/z002.tif", data, n / 2);
    path = (scratch_dir() / "stack").string();
  }
  expect_errors_only([&] {
    auto r = gridleap::open_volume(path, gridleap::RawOptions{});
    read_volume(*r);
  });
  return 0;
}
