#pragma once
// Movie jobs of the server (POST /api/v1/jobs): batch jobs (proto/batch-job.schema.json, the
// dataset named by its catalog id) run by server/batch on a thread of their own, one job at a
// time, so a movie never waits on the stream sessions' render thread nor holds it up (passes
// share the device pool, which a renderer locks for one pass at a time). Every job writes into
// its own folder under the server's jobs folder; when the frames are done they are packed into
// frames.zip (and frames.mp4 where ffmpeg is installed), each written under a temporary name and
// renamed. Thread-safe.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "net/catalog.h"
#include "render/frame_renderer.h"

namespace gridleap::net {

struct JobLimits {
  int max_queued = 4;            // waiting or running; more is a 503
  int max_kept = 16;             // finished jobs kept (and their folders); the oldest go first
  int max_frames = 3600;         // per job
  int max_edge = 4096;           // width and height
};

class JobService {
 public:
  // jobs_dir: the folder the server owns for job output; empty: a private folder under the
  // system's temporary folder, removed by the destructor.
  JobService(Catalog& catalog, RendererConfig cfg, std::string jobs_dir, JobLimits limits = {});
  ~JobService();  // stops: the frame under way finishes, waiting jobs are dropped
  JobService(const JobService&) = delete;
  JobService& operator=(const JobService&) = delete;

  void stop();

  // Validates body and queues it. Returns the job's status object. Throws UsageError naming the
  // field (400), NotFound for an unknown dataset (404), Busy when the queue is full (503).
  struct NotFound : std::runtime_error { using std::runtime_error::runtime_error; };
  struct Busy : std::runtime_error { using std::runtime_error::runtime_error; };
  nlohmann::json submit(const nlohmann::json& body);

  // {id, state: queued|running|done|failed, frames_total, frames_done, error?, mp4}; nullopt
  // for an unknown id.
  std::optional<nlohmann::json> status(const std::string& id);
  // The path of a finished job's file ("frames.zip" or "frames.mp4"), or "" when there is none
  // (unknown id, not finished, no mp4). *known tells an unknown id from one not ready.
  std::string output(const std::string& id, const std::string& file, bool* known);

  const std::string& folder() const { return dir_; }

 private:
  struct Entry {
    std::string id;
    nlohmann::json spec;
    std::string state = "queued";
    int frames_total = 0, frames_done = 0;
    std::string error;
    bool mp4 = false;
  };
  void loop();
  void run(const std::string& id);
  nlohmann::json describe(const Entry& e) const;
  void forget_old_locked();

  Catalog& catalog_;
  RendererConfig cfg_;
  JobLimits limits_;
  std::string dir_;
  bool own_dir_ = false;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::string> queue_;
  std::map<std::string, Entry> jobs_;
  std::deque<std::string> finished_;  // oldest first
  bool stop_ = false;
  std::thread thread_;
};

// Writes a zip of the files (stored, not deflated: the frames are compressed images already) to
// zip_path, atomically. Throws Error.
void write_zip(const std::string& zip_path, const std::vector<std::string>& files);

}  // namespace gridleap::net
