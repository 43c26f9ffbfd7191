// Headerless raw: the first 5 bytes are the import command line (dtype, byte order, dims of 1 to
// 64 each), the rest is the file; sizes that disagree with the file must be refused.
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  using namespace gridleap::fuzz;
  if (n < 5) return 0;
  clear_scratch();
  RawOptions o;
  o.dtype = DType(data[0] % 4);
  o.big_endian = data[0] & 4;
  o.dims = Dims3{int64_t(data[1] % 64) + 1, int64_t(data[2] % 64) + 1,
                 int64_t(data[3] % 64) + 1};
  o.spacing = {1.0 + data[4] % 3, 1, 1};
  std::string path = write_scratch("input.raw", data + 5, n - 5);
  expect_errors_only([&] {
    auto r = open_volume(path, o);
    read_volume(*r);
  });
  return 0;
}
