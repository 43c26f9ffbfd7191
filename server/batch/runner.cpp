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
struct FrameCopy {
  ImageRGBA image;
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

RunResult run_batch(const Job& job, const RunOptions& opts) {
  auto t_start = std::chrono::steady_clock::now();
  RunResult res;
  res.frames_total = job.frames();
  // Opened first, so a missing or corrupt dataset leaves no output folder behind.
  std::shared_ptr<BrickSource> src = opts.source ? opts.source : open_source(job.dataset, job.cache_mb << 20);
  std::error_code ec;
  fs::create_directories(opts.out_dir, ec);
  if (ec) throw Error(opts.out_dir + ": cannot create the output folder: " + ec.message());

  std::vector<int> todo;
  std::vector<int> skipped;
  {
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
    // A killed run leaves write_file_atomic's temporaries (".NAME.tmp.XXXXXX"). Frames of this
    // shard are written by no one else, and the manifest only under the lock we hold.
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
    for (int i = 0; i < job.frames(); ++i) {
      if (!opts.shard.owns(i)) continue;
      auto it = done.find(i);
      bool intact = opts.resume && it != done.end() &&
                    sha256_file((fs::path(opts.out_dir) / job.frame_name(i)).string()) == it->second;
      (intact ? skipped : todo).push_back(i);
    }
  }
  res.skipped = int(skipped.size());
  if (opts.on_event)
    opts.on_event({{"event", "start"}, {"frames_total", job.frames()}, {"shard", {opts.shard.k, opts.shard.n}},
                   {"to_render", todo.size()}, {"skipped", skipped.size()}, {"job_digest", job.digest}});
  if (todo.empty()) {
    res.seconds = ms_since(t_start) / 1000;
    if (opts.on_event) opts.on_event({{"event", "done"}, {"rendered", 0}, {"skipped", res.skipped}, {"seconds", res.seconds}});
    return res;
  }

  std::unique_ptr<FrameRenderer> renderer;
  const auto range = src->info().value_range;
  const std::string dataset_label = job.spec["dataset"].get<std::string>();

  Progress bar("batch", todo.size(), opts.progress_bar);
  double rendered_ms = 0;
  // Frame n is encoded, hashed, written and recorded on another thread while frame n + 1
  // renders; one at a time, so the manifest stays in frame order.
  std::future<void> writing;
  auto t_prev = std::chrono::steady_clock::now();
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
    auto frame = std::make_shared<FrameCopy>();
    frame->image = renderer->image();
    for (const auto& l : job.layers) {
      if (l == "depth") frame->layers["depth"] = renderer->depth_layer();
      if (l == "lod") frame->layers["lod"] = renderer->lod_layer();
      if (l == "classification") frame->layers["classification"] = renderer->class_layer();
    }
    if (writing.valid()) writing.get();  // rethrows the last frame's write error
    writing = std::async(std::launch::async, [&, i, n, frame, st, cam, tf] {
      std::vector<uint8_t> bytes;
      if (job.format == ImageFormat::Exr) {
        ExrExtras ex;
        ex.layers = frame->layers;
        // Only what the frame depends on goes in the header (no time, host or path), so a
        // frame's bytes are the same whoever renders it and whenever.
        ex.attributes["gridleap.camera"] = camera_json(cam).dump();
        ex.attributes["gridleap.tf_digest"] = tf_digest(tf);
        ex.attributes["gridleap.dataset"] = dataset_label;
        ex.attributes["gridleap.version"] = GRIDLEAP_VERSION;
        ex.attributes["gridleap.frame"] = std::to_string(i);
        bytes = encode_exr(frame->image, ex);
      } else {
        bytes = encode_png(frame->image, job.background);
      }
      std::string name = job.frame_name(i);
      write_file_atomic((fs::path(opts.out_dir) / name).string(), bytes);
      // A frame's time: from the end of the last frame's render to the end of its own write
      // (with the overlap, the sum over frames is the job's wall time).
      auto t_now = std::chrono::steady_clock::now();
      double ms = std::chrono::duration<double, std::milli>(t_now - t_prev).count();
      t_prev = t_now;
      rendered_ms += ms;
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
      record_frame(opts.out_dir, job, entry);
      ++res.rendered;
      if (!st.converged) ++res.not_converged;
      bar.add(1);
      if (opts.on_event) {
        double eta = rendered_ms / double(n + 1) * double(todo.size() - n - 1) / 1000;
        opts.on_event({{"event", "frame"}, {"frame", i}, {"file", name}, {"converged", st.converged},
                       {"passes", st.passes}, {"ms", ms}, {"done", n + 1}, {"to_render", todo.size()},
                       {"eta_s", eta}});
      }
    });
  }
  if (writing.valid()) writing.get();
  bar.finish();
  res.seconds = ms_since(t_start) / 1000;
  if (opts.on_event)
    opts.on_event({{"event", "done"}, {"rendered", res.rendered}, {"skipped", res.skipped},
                   {"not_converged", res.not_converged}, {"seconds", res.seconds}});
  return res;
}

}  // namespace gridleap::batch
