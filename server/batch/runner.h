#pragma once
// Runs a batch job into a folder: frames written atomically, a manifest rewritten atomically
// after each one, so a job killed at any moment can be resumed to the same files.
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "batch/job.h"
#include "store/brick_source.h"

namespace gridleap::batch {

struct Shard {
  int k = 0, n = 1;
  bool owns(int frame) const { return frame % n == k; }
};
// "K/N" with 0 <= K < N; throws UsageError naming `what`.
Shard parse_shard(const std::string& s, const std::string& what = "--shard");

struct RunOptions {
  std::string out_dir;
  bool resume = false;
  Shard shard;
  bool progress_bar = true;  // drawn only when stderr is a terminal
  // Receives one JSON object per event (start, frame, skip, done); the CLI prints them as JSON
  // lines when stderr is not a terminal.
  std::function<void(const nlohmann::json&)> on_event;
  // A source opened by the caller (tests, benches); otherwise open_source(job.dataset).
  std::shared_ptr<BrickSource> source;
};

struct RunResult {
  int frames_total = 0, rendered = 0, skipped = 0, not_converged = 0;
  double seconds = 0;
};

RunResult run_batch(const Job& job, const RunOptions& opts);

// Hex SHA-256 of bytes (OpenSSL), the checksum the manifest keeps per frame.
std::string sha256_hex(const std::vector<uint8_t>& bytes);
std::string sha256_file(const std::string& path);  // "" when the file cannot be read

// The manifest of out_dir ({} when there is none); throws Error when it is corrupt.
nlohmann::json read_manifest(const std::string& out_dir);

}  // namespace gridleap::batch
