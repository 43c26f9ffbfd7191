#pragma once
// Shared by `gridleap bench render` and `gridleap bench paper`: the paper's scenarios (a rotation
// and a zoom-in, design reference section 4.1), a frame loop that times every pass, and the
// process figures (peak RSS, machine).
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/tf.h"
#include "render/frame_renderer.h"
#include "store/brick_source.h"
#include "store/volume_reader.h"

namespace gridleap::batch {

struct Scenario {
  std::string name;  // "rotation" or "zoom"
  std::vector<Camera> cameras;
};
// A full turn about z at 20 degrees elevation, distance 2.2 (the whole volume in view).
Scenario rotation_scenario(int frames);
// From far (distance 4, coarse levels suffice) to slightly past filling the screen (0.75).
Scenario zoom_scenario(int frames);

struct FrameRecord {
  bool converged = false;
  int passes = 0;
  bool preview = false;      // the first pass was a preview at 1/FrameParams::preview of the size
  double first_pass_ms = 0;  // begin_frame to the end of the first pass: the first whole image
  double wall_ms = 0;        // begin_frame to convergence
  PassStats total;           // summed over the frame's passes (working set: the max)
  std::vector<PassStats> per_pass;
  std::vector<double> pass_end_ms;  // begin_frame to the end of each pass
  // Each pass's picture against the frame's last (converged) one, over the pixels the volume
  // covers (psnr_rgb8_covered); empty unless score_passes ran.
  std::vector<double> pass_psnr_db;
  double full_size_ms() const;  // end of the first pass at the frame's size (after the preview)
  // End of the first pass within db of the last one; < 0 without scores.
  double within_db_ms(double db) const;
  nlohmann::json to_json(bool with_passes) const;
};

// Renders one frame pass by pass. If pass_images is given, the picture after each pass is kept
// (the copies are not counted in the frame's times).
FrameRecord timed_frame(FrameRenderer& r, const Camera& cam, const TransferFunction& tf,
                        const FrameParams& p, std::vector<ImageRGBA>* pass_images = nullptr);
// Fills f.pass_psnr_db from the pictures timed_frame kept.
void score_passes(FrameRecord& f, const std::vector<ImageRGBA>& pass_images);
// The dB figure of a JSON document: "inf" where the pictures are identical.
nlohmann::json db_json(double db);

struct ScenarioResult {
  std::string name;
  std::vector<FrameRecord> frames;
  nlohmann::json to_json(bool with_passes) const;  // frames and a summary
};
// score: keep each pass's picture and score it against the frame's last (score_passes).
ScenarioResult run_scenario(FrameRenderer& r, const Scenario& s, const TransferFunction& tf,
                            const FrameParams& p, bool score = false);

double median(std::vector<double> v);
uint64_t peak_rss_bytes();  // getrusage(RUSAGE_SELF).ru_maxrss
nlohmann::json machine_json();  // CPU model, cores, memory, kernel, date (UTC)
nlohmann::json source_json(const BrickSource& src);  // dims, dtype, levels, virtual bytes
uint64_t virtual_bytes(const SourceInfo& info);     // level 0 voxels times the voxel size

Engine parse_engine(const std::string& s);      // vulkan | reference; UsageError
Strategy parse_strategy(const std::string& s);  // greedy | global; UsageError
void parse_size(const std::string& s, int* w, int* h, const std::string& what);  // WxH

// Level 0 of a source as a VolumeReader (to import procedural fields into stores, or dump them).
class SourceReader : public VolumeReader {
 public:
  explicit SourceReader(std::shared_ptr<BrickSource> src);
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t n, void* out) override;

 private:
  std::shared_ptr<BrickSource> src_;
  VolumeInfo info_;
};

// Writes level 0 as headerless raw (x fastest, host byte order), slab by slab.
void dump_raw(BrickSource& src, const std::string& path);

}  // namespace gridleap::batch
