#include "batch/runner.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <iterator>
#include <map>

#include "core/error.h"
#include "core/progress.h"
#include "image/encode.h"
#include "render/frame_renderer.h"

namespace gridleap::batch {
namespace fs = std::filesystem;

namespace {

// What a frame's writer needs of the renderer, copied before the next frame renders.
// What the writer needs of a rendered frame: the 8-bit pixels for a PNG (read straight from the
// renderer's output, a sixth of the float image's bytes), the float image and layers for an EXR.
struct FrameCopy {
  ImageRGBA image;
  std::vector<uint8_t> rgb;
  int width = 0, height = 0;
  std::map<std::string, std::vector<float>> layers;
};

const char* kManifest = "manifest.json";
const char* kLock = ".manifest.lock";

// Shards of one job may share a folder (a scheduler array on a shared file system): every
// manifest update is a read-merge-rewrite under an exclusive flock, released by the kernel
// even when the holder is killed.
class ManifestLock {
 public:
  explicit ManifestLock(const std::string& dir) {
    std::string p = (fs::path(dir) / kLock).string();
    fd_ = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error(p + ": cannot open the lock file: " + std::strerror(errno));
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno != EINTR) {
        ::close(fd_);
        throw Error(p + ": cannot lock: " + std::strerror(errno));
      }
    }
  }
  ~ManifestLock() {
    if (fd_ >= 0) {
      ::flock(fd_, LOCK_UN);
      ::close(fd_);
    }
  }
  ManifestLock(const ManifestLock&) = delete;
  ManifestLock& operator=(const ManifestLock&) = delete;

 private:
  int fd_ = -1;
};

nlohmann::json camera_json(const Camera& c) { return camera_to_json(c); }

void write_manifest(const std::string& dir, const nlohmann::json& m) {
  std::string s = m.dump(1);
  s.push_back('\n');
  write_file_atomic((fs::path(dir) / kManifest).string(), std::vector<uint8_t>(s.begin(), s.end()));
}

nlohmann::json fresh_manifest(const Job& job) {
  nlohmann::json m;
  m["gridleap_version"] = GRIDLEAP_VERSION;
  m["job_digest"] = job.digest;
  m["job"] = job.spec;
  m["frames_total"] = job.frames();
  m["frames"] = nlohmann::json::array();
  return m;
}

// Adds (or replaces) one frame's entry, keeping the list sorted by index.
void record_frame(const std::string& dir, const Job& job, const nlohmann::json& entry) {
  ManifestLock lock(dir);
  nlohmann::json m = read_manifest(dir);
  if (m.empty() || m.value("job_digest", "") != job.digest) m = fresh_manifest(job);
  auto& frames = m["frames"];
  int idx = entry["index"];
  nlohmann::json out = nlohmann::json::array();
  bool placed = false;
  for (auto& f : frames) {
    int fi = f["index"];
    if (fi == idx) continue;
    if (!placed && fi > idx) {
      out.push_back(entry);
      placed = true;
    }
    out.push_back(f);
  }
  if (!placed) out.push_back(entry);
  m["frames"] = std::move(out);
  write_manifest(dir, m);
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

Shard parse_shard(const std::string& s, const std::string& what) {
  auto slash = s.find('/');
  Shard sh;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    size_t a = 0, b = 0;
    sh.k = std::stoi(s.substr(0, slash), &a);
    sh.n = std::stoi(s.substr(slash + 1), &b);
    if (a != slash || b != s.size() - slash - 1) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    throw UsageError(what + ": '" + s + "' is not K/N (for example 0/4)");
  }
  if (sh.n < 1 || sh.k < 0 || sh.k >= sh.n)
    throw UsageError(what + ": '" + s + "' needs 0 <= K < N");
  return sh;
}

std::string sha256_hex(const std::vector<uint8_t>& bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr) != 1)
    throw Error("SHA-256 failed (OpenSSL)");
  const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) {
    out.push_back(hex[md[i] >> 4]);
    out.push_back(hex[md[i] & 15]);
  }
  return out;
}

std::string sha256_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return "";
  return sha256_hex(bytes);
}

nlohmann::json read_manifest(const std::string& out_dir) {
  std::string p = (fs::path(out_dir) / kManifest).string();
  std::ifstream in(p);
  if (!in) return nlohmann::json::object();
  try {
    nlohmann::json m = nlohmann::json::parse(in);
    if (!m.is_object() || !m.contains("frames") || !m["frames"].is_array())
      throw Error(p + ": not a gridleap batch manifest");
    return m;
  } catch (const nlohmann::json::exception& e) {
    // Written by rename, so a torn manifest means someone else wrote it.
    throw Error(p + ": corrupt manifest (" + std::string(e.what()) + ")");
  }
}

namespace {

// The frames of this shard still to render and those a resume may skip, as their indices.
struct FramePlan {
  std::vector<int> todo, skipped;
};

// A killed run leaves write_file_atomic's temporaries (".NAME.tmp.XXXXXX"). Frames of this
// shard are written by no one else, and the manifest only under the lock the caller holds.
void remove_stale_temporaries(const Job& job, const RunOptions& opts) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(opts.out_dir, ec)) {
    std::string n = e.path().filename().string();
    auto tmp = n.find(".tmp.");
    if (n.size() < 2 || n[0] != '.' || tmp == std::string::npos) continue;
    std::string target = n.substr(1, tmp - 1);
    bool ours = target == kManifest;
    if (!ours && target.rfind("frame_", 0) == 0) {
      int idx = std::atoi(target.c_str() + 6);
      ours = target == job.frame_name(idx) && opts.shard.owns(idx);
    }
    if (ours) fs::remove(e.path(), ec);
  }
}

// Under the manifest lock: refuses another job's folder, starts the manifest of a new one, and
// sorts this shard's frames into those to render and those already written intact.
FramePlan plan_frames(const Job& job, const RunOptions& opts) {
  FramePlan plan;
  ManifestLock lock(opts.out_dir);
  nlohmann::json m = read_manifest(opts.out_dir);
  std::map<int, std::string> done;  // index -> checksum
  if (!m.empty()) {
    if (m.value("job_digest", "") != job.digest && !m["frames"].empty())
      throw UsageError(opts.out_dir + "/" + kManifest + ": belongs to another job (digest " +
                       m.value("job_digest", "?") + ", this job " + job.digest +
                       "); use another folder");
    for (auto& f : m["frames"]) done[f["index"].get<int>()] = f.value("sha256", "");
  } else {
    write_manifest(opts.out_dir, fresh_manifest(job));
  }
  remove_stale_temporaries(job, opts);
  for (int i = 0; i < job.frames(); ++i) {
    if (!opts.shard.owns(i)) continue;
    auto it = done.find(i);
    bool intact = opts.resume && it != done.end() &&
                  sha256_file((fs::path(opts.out_dir) / job.frame_name(i)).string()) == it->second;
    (intact ? plan.skipped : plan.todo).push_back(i);
  }
  return plan;
}

std::shared_ptr<FrameCopy> copy_frame(const FrameRenderer& renderer, const Job& job) {
  auto frame = std::make_shared<FrameCopy>();
  frame->width = job.width;
  frame->height = job.height;
  if (job.format != ImageFormat::Exr) {
    frame->rgb = renderer.rgb8(job.background);
    return frame;
  }
  frame->image = renderer.image();
  for (const auto& l : job.layers) {
    if (l == "depth") frame->layers["depth"] = renderer.depth_layer();
    if (l == "lod") frame->layers["lod"] = renderer.lod_layer();
    if (l == "classification") frame->layers["classification"] = renderer.class_layer();
  }
  return frame;
}

std::vector<uint8_t> encode_frame(const Job& job, const FrameCopy& frame, const Camera& cam,
                                  const TransferFunction& tf, int i,
                                  const std::string& dataset_label) {
  if (job.format != ImageFormat::Exr) return encode_png_rgb8(frame.rgb, frame.width, frame.height);
  ExrExtras ex;
  ex.layers = frame.layers;
  // Only what the frame depends on goes in the header (no time, host or path), so a
  // frame's bytes are the same whoever renders it and whenever.
  ex.attributes["gridleap.camera"] = camera_json(cam).dump();
  ex.attributes["gridleap.tf_digest"] = tf_digest(tf);
  ex.attributes["gridleap.dataset"] = dataset_label;
  ex.attributes["gridleap.version"] = GRIDLEAP_VERSION;
  ex.attributes["gridleap.frame"] = std::to_string(i);
  return encode_exr(frame.image, ex);
}

// Encodes, hashes, writes and records rendered frames, one at a time (so the manifest stays
// in frame order), and keeps the run's counts, progress and frame times.
class FrameWriter {
 public:
  FrameWriter(const Job& job, const RunOptions& opts, size_t to_render, RunResult& res)
      : job_(job), opts_(opts), to_render_(to_render), res_(res),
        dataset_label_(job.spec["dataset"].get<std::string>()),
        bar_("batch", to_render, opts.progress_bar), t_prev_(std::chrono::steady_clock::now()) {}

  // Frame i, the n-th of this run's frames.
  void write(int i, size_t n, const FrameCopy& frame, const FrameStats& st, const Camera& cam,
             const TransferFunction& tf) {
    std::vector<uint8_t> bytes = encode_frame(job_, frame, cam, tf, i, dataset_label_);
    std::string name = job_.frame_name(i);
    write_file_atomic((fs::path(opts_.out_dir) / name).string(), bytes);
    // A frame's time: from the end of the last frame's render to the end of its own write
    // (with the overlap, the sum over frames is the job's wall time).
    auto t_now = std::chrono::steady_clock::now();
    double ms = std::chrono::duration<double, std::milli>(t_now - t_prev_).count();
    t_prev_ = t_now;
    rendered_ms_ += ms;
    nlohmann::json entry = {{"index", i},
                            {"file", name},
                            {"sha256", sha256_hex(bytes)},
                            {"bytes", bytes.size()},
                            {"converged", st.converged},
                            {"passes", st.passes},
                            {"ms", ms},
                            {"camera", camera_json(cam)},
                            {"tf_digest", tf_digest(tf)},
                            {"stats", st.total.to_json()}};
    record_frame(opts_.out_dir, job_, entry);
    ++res_.rendered;
    if (!st.converged) ++res_.not_converged;
    bar_.add(1);
    if (opts_.on_event) {
      double eta = rendered_ms_ / double(n + 1) * double(to_render_ - n - 1) / 1000;
      opts_.on_event({{"event", "frame"}, {"frame", i}, {"file", name}, {"converged", st.converged},
                      {"passes", st.passes}, {"ms", ms}, {"done", n + 1}, {"to_render", to_render_},
                      {"eta_s", eta}});
    }
  }

  void finish() { bar_.finish(); }

 private:
  const Job& job_;
  const RunOptions& opts_;
  const size_t to_render_;
  RunResult& res_;
  const std::string dataset_label_;
  Progress bar_;
  std::chrono::steady_clock::time_point t_prev_;
  double rendered_ms_ = 0;
};

// Renders the planned frames in order, each written while the next renders.
void render_frames(const Job& job, const RunOptions& opts, const std::shared_ptr<BrickSource>& src,
                   const std::vector<int>& todo, RunResult& res) {
  std::unique_ptr<FrameRenderer> renderer;
  const auto range = src->info().value_range;
  FrameWriter writer(job, opts, todo.size(), res);
  std::future<void> writing;
  for (size_t n = 0; n < todo.size(); ++n) {
    int i = todo[n];
    const Camera& cam = job.cameras[size_t(i)];
    TransferFunction tf = job.tf_at(i, range);
    // A converged frame depends only on its inputs (docs/rendering.md, "Determinism"), so one
    // warm renderer serves every frame and a resumed or sharded job still writes the same
    // bytes. reuse_renderer false gives each frame its own (the source and host cache stay).
    FrameParams params = job.params;
    if (!renderer || !job.reuse_renderer) {
      renderer.reset();
      renderer = make_renderer(src, job.config);
    } else {
      params.preview = 0;  // a preview pages in a cold renderer's bricks; a warm one has them
    }
    FrameStats st = render_frame(*renderer, cam, tf, params);
    std::shared_ptr<FrameCopy> frame = copy_frame(*renderer, job);
    if (writing.valid()) writing.get();  // rethrows the last frame's write error
    writing = std::async(std::launch::async, [&writer, i, n, frame, st, cam, tf] {
      writer.write(i, n, *frame, st, cam, tf);
    });
  }
  if (writing.valid()) writing.get();
  writer.finish();
}

}  // namespace

RunResult run_batch(const Job& job, const RunOptions& opts) {
  auto t_start = std::chrono::steady_clock::now();
  RunResult res;
  res.frames_total = job.frames();
  // Opened first, so a missing or corrupt dataset leaves no output folder behind.
  std::shared_ptr<BrickSource> src = opts.source ? opts.source : open_source(job.dataset, job.cache_mb << 20);
  std::error_code ec;
  fs::create_directories(opts.out_dir, ec);
  if (ec) throw Error(opts.out_dir + ": cannot create the output folder: " + ec.message());

  const FramePlan plan = plan_frames(job, opts);
  const std::vector<int>& todo = plan.todo;
  res.skipped = int(plan.skipped.size());
  if (opts.on_event)
    opts.on_event({{"event", "start"}, {"frames_total", job.frames()}, {"shard", {opts.shard.k, opts.shard.n}},
                   {"to_render", todo.size()}, {"skipped", plan.skipped.size()}, {"job_digest", job.digest}});
  if (todo.empty()) {
    res.seconds = ms_since(t_start) / 1000;
    if (opts.on_event) opts.on_event({{"event", "done"}, {"rendered", 0}, {"skipped", res.skipped}, {"seconds", res.seconds}});
    return res;
  }

  render_frames(job, opts, src, todo, res);
  res.seconds = ms_since(t_start) / 1000;
  if (opts.on_event)
    opts.on_event({{"event", "done"}, {"rendered", res.rendered}, {"skipped", res.skipped},
                   {"not_converged", res.not_converged}, {"seconds", res.seconds}});
  return res;
}

}  // namespace gridleap::batch
