// Batch job files (proto/batch-job.schema.json): the schema, then the expansion into frames
// (camera paths, TF keyframes) that `gridleap batch` runs, and the TF of every frame.
#include "batch/job.h"
#include "json_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap;
  return fuzz::fuzz_json(data, n, [](const nlohmann::json& j) {
    batch::Job job = batch::parse_job(j, "job.json", fuzz::scratch_dir().string());
    for (int f = 0; f < job.frames() && f < 64; ++f) {
      validate_camera(job.cameras[size_t(f)], job.frame_name(f));
      job.tf_at(f, {0.0, 1.0});
    }
  });
}
