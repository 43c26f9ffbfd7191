#include "net/job_service.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zip.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include "batch/job.h"
#include "batch/runner.h"
#include "core/error.h"

extern char** environ;

namespace gridleap::net {

namespace fs = std::filesystem;

namespace {

struct Cancelled : std::runtime_error {
  Cancelled() : std::runtime_error("the server stopped") {}
};

std::string random_id() {
  std::random_device rd;
  std::uniform_int_distribution<uint64_t> d;
  char buf[20];
  std::snprintf(buf, sizeof buf, "j%016llx", static_cast<unsigned long long>(d(rd)));
  return buf;
}

// Which options of a batch job the server decides itself: the renderer is the server's.
constexpr const char* kServerOptions[] = {"engine", "brick", "pool_mb", "cache_mb", "hash_size", "threads", "device"};

std::string find_ffmpeg() {
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::string p = path;
  for (size_t a = 0; a <= p.size();) {
    size_t b = p.find(':', a);
    if (b == std::string::npos) b = p.size();
    fs::path f = fs::path(p.substr(a, b - a)) / "ffmpeg";
    if (b > a && ::access(f.c_str(), X_OK) == 0) return f.string();
    a = b + 1;
  }
  return "";
}

// frames.mp4 from the PNG frames; false when ffmpeg failed (the zip is still there).
bool make_mp4(const std::string& ffmpeg, const fs::path& frames, const fs::path& out) {
  fs::path tmp = out.parent_path() / ("." + out.filename().string() + ".tmp.mp4");
  std::string pattern = (frames / "frame_%05d.png").string(), tmps = tmp.string();
  // Even dimensions: yuv420p (what players take) needs them.
  std::vector<std::string> args = {ffmpeg, "-nostdin", "-loglevel", "error", "-y", "-framerate", "24",
                                   "-i", pattern, "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                                   "-c:v", "libx264", "-pix_fmt", "yuv420p", tmps};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid;
  if (posix_spawn(&pid, ffmpeg.c_str(), nullptr, nullptr, argv.data(), environ) != 0) return false;
  int st = 0;
  if (waitpid(pid, &st, 0) != pid || !WIFEXITED(st) || WEXITSTATUS(st) != 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    return false;
  }
  std::error_code ec;
  fs::rename(tmp, out, ec);
  return !ec;
}

}  // namespace

void write_zip(const std::string& zip_path, const std::vector<std::string>& files) {
  fs::path out(zip_path);
  std::string tmp = (out.parent_path() / ("." + out.filename().string() + ".tmp")).string();
  std::error_code ec;
  fs::remove(tmp, ec);
  int err = 0;
  zip_t* z = zip_open(tmp.c_str(), ZIP_CREATE | ZIP_EXCL, &err);
  if (!z) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, err);
    std::string msg = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw Error(tmp + ": cannot create the zip: " + msg);
  }
  for (const auto& f : files) {
    std::string name = fs::path(f).filename().string();
    zip_source_t* s = zip_source_file(z, f.c_str(), 0, -1);
    zip_int64_t idx = s ? zip_file_add(z, name.c_str(), s, ZIP_FL_ENC_UTF_8) : -1;
    if (idx < 0) {
      if (s) zip_source_free(s);
      std::string msg = zip_strerror(z);
      zip_discard(z);
      throw Error(f + ": cannot add to the zip: " + msg);
    }
    zip_set_file_compression(z, zip_uint64_t(idx), ZIP_CM_STORE, 0);
  }
  if (zip_close(z) != 0) {
    std::string msg = zip_strerror(z);
    zip_discard(z);
    fs::remove(tmp, ec);
    throw Error(tmp + ": cannot write the zip: " + msg);
  }
  fs::rename(tmp, out, ec);
  if (ec) throw Error(zip_path + ": cannot rename the zip into place: " + ec.message());
}

JobService::JobService(Catalog& catalog, RendererConfig cfg, std::string jobs_dir, JobLimits limits)
    : catalog_(catalog), cfg_(cfg), limits_(limits), dir_(std::move(jobs_dir)) {
  std::error_code ec;
  if (dir_.empty()) {
    std::string tmpl = (fs::temp_directory_path() / "gridleap-jobs-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw Error(tmpl + ": cannot make the jobs folder");
    dir_ = tmpl;
    own_dir_ = true;
  } else {
    fs::create_directories(dir_, ec);
    if (ec) throw UsageError("--jobs-dir " + dir_ + ": " + ec.message());
  }
  thread_ = std::thread([this] { loop(); });
}

JobService::~JobService() {
  stop();
  if (own_dir_) {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
}

void JobService::stop() {
  {
    std::lock_guard lk(mu_);
    stop_ = true;
    for (auto& id : queue_) {
      jobs_[id].state = "failed";
      jobs_[id].error = "the server stopped";
    }
    queue_.clear();
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

nlohmann::json JobService::submit(const nlohmann::json& body) {
  const std::string where = "request body";
  batch::validate_job_schema(body, where);
  std::string id = body["dataset"];
  if (!catalog_.contains(id)) throw NotFound("dataset '" + id + "' is not in the catalog");
  if (body.contains("options"))
    for (const char* k : kServerOptions)
      if (body["options"].contains(k))
        throw UsageError(where + ": options." + k + ": set by the server, not by a job");
  batch::Job job = batch::parse_job(body, where, "");
  if (job.frames() > limits_.max_frames)
    throw UsageError(where + ": camera_path: " + std::to_string(job.frames()) + " frames, at most " +
                     std::to_string(limits_.max_frames) + " a job");
  if (job.width > limits_.max_edge || job.height > limits_.max_edge)
    throw UsageError(where + ": " + std::string(job.width > limits_.max_edge ? "width" : "height") +
                     ": at most " + std::to_string(limits_.max_edge) + " pixels");
  std::lock_guard lk(mu_);
  if (stop_) throw Busy("server shutting down");
  if (int(queue_.size()) + 1 > limits_.max_queued) throw Busy("job queue full");
  Entry e;
  e.id = random_id();
  while (jobs_.count(e.id)) e.id = random_id();
  e.spec = body;
  e.frames_total = job.frames();
  queue_.push_back(e.id);
  auto& stored = jobs_[e.id] = std::move(e);
  cv_.notify_all();
  return describe(stored);
}

nlohmann::json JobService::describe(const Entry& e) const {
  nlohmann::json j = {{"id", e.id},
                      {"state", e.state},
                      {"frames_total", e.frames_total},
                      {"frames_done", e.frames_done},
                      {"mp4", e.mp4}};
  if (!e.error.empty()) j["error"] = e.error;
  return j;
}

std::optional<nlohmann::json> JobService::status(const std::string& id) {
  std::lock_guard lk(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  return describe(it->second);
}

std::string JobService::output(const std::string& id, const std::string& file, bool* known) {
  std::lock_guard lk(mu_);
  auto it = jobs_.find(id);
  *known = it != jobs_.end();
  if (!*known || it->second.state != "done") return "";
  if (file == "frames.mp4" && !it->second.mp4) return "";
  if (file != "frames.zip" && file != "frames.mp4") return "";
  return (fs::path(dir_) / id / file).string();
}

void JobService::forget_old_locked() {
  while (int(finished_.size()) > limits_.max_kept) {
    std::string old = finished_.front();
    finished_.pop_front();
    jobs_.erase(old);
    std::error_code ec;
    fs::remove_all(fs::path(dir_) / old, ec);
  }
}

void JobService::loop() {
  for (;;) {
    std::string id;
    {
      std::unique_lock lk(mu_);
      cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      id = queue_.front();
      queue_.pop_front();
      jobs_[id].state = "running";
    }
    run(id);
    std::lock_guard lk(mu_);
    finished_.push_back(id);
    forget_old_locked();
  }
}

void JobService::run(const std::string& id) {
  nlohmann::json spec;
  {
    std::lock_guard lk(mu_);
    spec = jobs_[id].spec;
  }
  fs::path folder = fs::path(dir_) / id, frames = folder / "frames";
  std::string error;
  bool mp4 = false;
  try {
    batch::Job job = batch::parse_job(spec, "job " + id, "");
    job.config = cfg_;
    job.config.final_only_frames = !job.params.progressive;
    job.params.preview = cfg_.engine == Engine::Vulkan ? kColdPreview : 0;
    batch::RunOptions opts;
    opts.out_dir = frames.string();
    opts.progress_bar = false;
    opts.source = catalog_.source(spec["dataset"].get<std::string>());
    opts.on_event = [this, &id](const nlohmann::json& ev) {
      std::lock_guard lk(mu_);
      if (stop_) throw Cancelled();
      if (ev["event"] == "frame") jobs_[id].frames_done = ev["done"].get<int>();
    };
    batch::run_batch(job, opts);
    std::vector<std::string> files;
    for (int i = 0; i < job.frames(); ++i) files.push_back((frames / job.frame_name(i)).string());
    write_zip((folder / "frames.zip").string(), files);
    if (job.format == ImageFormat::Png)
      if (std::string ff = find_ffmpeg(); !ff.empty()) mp4 = make_mp4(ff, frames, folder / "frames.mp4");
  } catch (const std::exception& e) {
    error = e.what();
  }
  std::lock_guard lk(mu_);
  Entry& e = jobs_[id];
  e.state = error.empty() ? "done" : "failed";
  e.error = error;
  e.mp4 = mp4;
}

}  // namespace gridleap::net
