// NIfTI-1 single files; the first byte chooses .nii or .nii.gz (nifticlib inflates the latter),
// the rest is the file.
#include "reader_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  if (n < 1) return 0;
  return gridleap::fuzz::fuzz_reader_file(data[0] & 1 ? "input.nii.gz" : "input.nii", data + 1, n - 1);
}
