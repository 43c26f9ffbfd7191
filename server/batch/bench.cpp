#include "batch/bench.h"

#include <sys/resource.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <thread>

#include "batch/job.h"
#include "core/error.h"

namespace gridleap::batch {

Scenario rotation_scenario(int frames) {
  Orbit o;
  o.frames = frames;
  o.elevation = 20;
  o.distance = 2.2;
  return {"rotation", orbit_path(o)};
}

Scenario zoom_scenario(int frames) {
  Zoom z;
  z.frames = frames;
  z.from = 4.0;
  z.to = 0.75;
  return {"zoom", zoom_path(z)};
}

namespace {
double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

FrameRecord timed_frame(FrameRenderer& r, const Camera& cam, const TransferFunction& tf,
                        const FrameParams& p, std::vector<ImageRGBA>* pass_images) {
  FrameRecord rec;
  double t0 = now_ms(), copies = 0;
  r.begin_frame(cam, tf, p);
  while (rec.passes < p.max_passes) {
    PassStats ps;
    bool done = r.pass(&ps);
    ++rec.passes;
    double end = now_ms();
    rec.pass_end_ms.push_back(end - t0 - copies);
    if (rec.passes == 1) rec.first_pass_ms = rec.pass_end_ms.back();
    rec.total.accumulate(ps);
    rec.per_pass.push_back(ps);
    if (pass_images) {
      pass_images->push_back(r.image());
      copies += now_ms() - end;
    }
    if (done) {
      rec.converged = true;
      break;
    }
  }
  rec.wall_ms = now_ms() - t0 - copies;
  // A preview pass never converges, and an engine without previews (the reference) converges
  // in its first pass.
  rec.preview = p.preview > 1 && rec.passes > 1;
  return rec;
}

void score_passes(FrameRecord& f, const std::vector<ImageRGBA>& pass_images) {
  f.pass_psnr_db.clear();
  for (const auto& img : pass_images) f.pass_psnr_db.push_back(psnr_rgb8_covered(img, pass_images.back()));
}

nlohmann::json db_json(double db) { return std::isfinite(db) ? nlohmann::json(db) : nlohmann::json("inf"); }

double FrameRecord::full_size_ms() const {
  size_t i = preview ? 1 : 0;
  return i < pass_end_ms.size() ? pass_end_ms[i] : wall_ms;
}

double FrameRecord::within_db_ms(double db) const {
  for (size_t i = 0; i < pass_psnr_db.size(); ++i)
    if (pass_psnr_db[i] >= db) return pass_end_ms[i];
  return -1;
}

nlohmann::json FrameRecord::to_json(bool with_passes) const {
  nlohmann::json j = {{"converged", converged}, {"passes", passes}, {"first_pass_ms", first_pass_ms},
                      {"full_size_ms", full_size_ms()}, {"wall_ms", wall_ms}, {"total", total.to_json()}};
  if (!pass_psnr_db.empty()) j["within_30db_ms"] = within_db_ms(30);
  if (with_passes) {
    j["per_pass"] = nlohmann::json::array();
    for (size_t i = 0; i < per_pass.size(); ++i) {
      auto pj = per_pass[i].to_json();
      pj["end_ms"] = pass_end_ms[i];
      if (i < pass_psnr_db.size()) pj["psnr_vs_converged_db"] = db_json(pass_psnr_db[i]);
      j["per_pass"].push_back(pj);
    }
  }
  return j;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

ScenarioResult run_scenario(FrameRenderer& r, const Scenario& s, const TransferFunction& tf,
                            const FrameParams& p, bool score) {
  ScenarioResult res;
  res.name = s.name;
  for (const auto& cam : s.cameras) {
    std::vector<ImageRGBA> imgs;
    res.frames.push_back(timed_frame(r, cam, tf, p, score ? &imgs : nullptr));
    if (score) score_passes(res.frames.back(), imgs);
  }
  return res;
}

nlohmann::json ScenarioResult::to_json(bool with_passes) const {
  nlohmann::json j;
  j["scenario"] = name;
  j["frames"] = nlohmann::json::array();
  std::vector<double> wall, warm, warm_full, passes;
  PassStats sum;
  uint64_t ws_max = 0, ws_bricks_max = 0;
  int converged = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto& f = frames[i];
    j["frames"].push_back(f.to_json(with_passes));
    wall.push_back(f.wall_ms);
    if (i > 0) warm.push_back(f.wall_ms), warm_full.push_back(f.full_size_ms());
    passes.push_back(f.passes);
    sum.accumulate(f.total);
    ws_max = std::max(ws_max, f.total.working_set_bytes);
    ws_bricks_max = std::max(ws_bricks_max, f.total.working_set_bricks);
    converged += f.converged;
  }
  double total = 0;
  for (double w : wall) total += w;
  j["summary"] = {
      {"frames", frames.size()},
      {"converged_frames", converged},
      {"first_image_ms", frames.empty() ? 0 : frames[0].first_pass_ms},
      {"first_full_size_ms", frames.empty() ? 0 : frames[0].full_size_ms()},
      {"first_converged_ms", frames.empty() ? 0 : frames[0].wall_ms},
      {"median_warm_full_size_ms", median(warm_full)},
      {"median_frame_ms", median(wall)},
      {"median_warm_frame_ms", median(warm)},
      {"mean_frame_ms", frames.empty() ? 0 : total / frames.size()},
      {"total_ms", total},
      {"median_passes", median(passes)},
      {"stages_ms",
       {{"raycast", sum.raycast_ms}, {"readback", sum.readback_ms}, {"io", sum.io_ms},
        {"decompress", sum.decompress_ms}, {"upload", sum.upload_ms}, {"classify", sum.classify_ms}, {"bounds", sum.bounds_ms},
        {"total", sum.total_ms}}},
      {"bricks_loaded", sum.bricks_loaded},
      {"bricks_evicted", sum.bricks_evicted},
      {"requests_dropped", sum.requests_dropped},
      {"working_set_bytes_max", ws_max},
      {"working_set_bricks_max", ws_bricks_max},
      {"samples", sum.samples}};
  if (!frames.empty() && !frames[0].pass_psnr_db.empty()) {
    std::vector<double> w30;
    for (size_t i = 1; i < frames.size(); ++i) w30.push_back(frames[i].within_db_ms(30));
    j["summary"]["first_within_30db_ms"] = frames[0].within_db_ms(30);
    j["summary"]["median_warm_within_30db_ms"] = median(w30);
  }
  return j;
}

uint64_t peak_rss_bytes() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return uint64_t(ru.ru_maxrss) * 1024;  // Linux reports kilobytes
}

nlohmann::json machine_json() {
  nlohmann::json j;
  std::ifstream cpu("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpu, line))
    if (line.rfind("model name", 0) == 0) {
      j["cpu"] = line.substr(line.find(':') + 2);
      break;
    }
  j["cores"] = std::thread::hardware_concurrency();
  std::ifstream mem("/proc/meminfo");
  while (std::getline(mem, line))
    if (line.rfind("MemTotal:", 0) == 0) {
      j["mem_total_kb"] = std::stoull(line.substr(9));
      break;
    }
  utsname u{};
  if (uname(&u) == 0) j["kernel"] = std::string(u.sysname) + " " + u.release;
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  j["date"] = buf;
  j["gridleap_version"] = GRIDLEAP_VERSION;
  return j;
}

uint64_t virtual_bytes(const SourceInfo& info) {
  return uint64_t(info.dims[0]) * uint64_t(info.dims[1]) * uint64_t(info.dims[2]) * dtype_size(info.dtype);
}

nlohmann::json source_json(const BrickSource& src) {
  const SourceInfo& i = src.info();
  nlohmann::json j = {{"spec", i.spec}, {"id", i.id}, {"dims", i.dims}, {"dtype", dtype_name(i.dtype)},
                      {"levels", i.levels.size()}, {"value_range", i.value_range},
                      {"virtual_bytes", virtual_bytes(i)}, {"disk_brick", i.disk_brick},
                      {"ghost", i.ghost}, {"compression", i.compression}, {"file_bytes", i.file_bytes}};
  return j;
}

Engine parse_engine(const std::string& s) {
  if (s == "vulkan") return Engine::Vulkan;
  if (s == "reference") return Engine::Reference;
  throw UsageError("--engine: '" + s + "' is neither vulkan nor reference");
}

Strategy parse_strategy(const std::string& s) {
  if (s == "greedy") return Strategy::Greedy;
  if (s == "global") return Strategy::Global;
  throw UsageError("--strategy: '" + s + "' is neither greedy nor global");
}

void parse_size(const std::string& s, int* w, int* h, const std::string& what) {
  auto x = s.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("x");
    size_t a = 0, b = 0;
    *w = std::stoi(s.substr(0, x), &a);
    *h = std::stoi(s.substr(x + 1), &b);
    if (a != x || b != s.size() - x - 1) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    throw UsageError(what + ": '" + s + "' is not WxH (for example 1920x1080)");
  }
  if (*w < 1 || *h < 1 || *w > 16384 || *h > 16384) throw UsageError(what + ": '" + s + "' is out of 1..16384");
}

SourceReader::SourceReader(std::shared_ptr<BrickSource> src) : src_(std::move(src)) {
  const SourceInfo& i = src_->info();
  info_.dims = i.dims;
  info_.dtype = i.dtype;
  info_.spacing = i.spacing;
  info_.metadata = i.metadata;
}

void SourceReader::read_slices(int64_t z0, int64_t n, void* out) {
  src_->read_box(0, {0, 0, z0}, {info_.dims[0], info_.dims[1], z0 + n}, out);
}

void dump_raw(BrickSource& src, const std::string& path) {
  const SourceInfo& i = src.info();
  std::string tmp = path + ".part";
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path + ": cannot write");
  size_t slice = size_t(i.dims[0]) * size_t(i.dims[1]) * dtype_size(i.dtype);
  int64_t slab = std::max<int64_t>(1, int64_t((64u << 20) / std::max<size_t>(slice, 1)));
  std::vector<char> buf;
  for (int64_t z = 0; z < i.dims[2]; z += slab) {
    int64_t n = std::min(slab, i.dims[2] - z);
    buf.resize(slice * size_t(n));
    src.read_box(0, {0, 0, z}, {i.dims[0], i.dims[1], z + n}, buf.data());
    out.write(buf.data(), std::streamsize(buf.size()));
  }
  out.close();
  if (!out) throw Error(path + ": write failed");
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error(path + ": cannot rename from " + tmp);
}

}  // namespace gridleap::batch
