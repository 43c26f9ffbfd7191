// NRRD (attached data, any encoding teem reads); a "data file:" line may name a detached file,
// which the reader must refuse or read without harm.
#include "reader_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  return gridleap::fuzz::fuzz_reader_file("input.nrrd", data, n);
}
