// gridleap bench import: build time, throughput, peak memory, ghost overhead and output size
// against the disk brick size (the design reference's Figures 6 and 8). Each brick size runs
// in its own child process so that every peak RSS is that import's own.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli/command.h"
#include "core/error.h"
#include "store/importer.h"
#include "store/source_reader.h"
#include "store/store.h"

namespace {
using namespace gridleap;

struct BenchArgs {
  std::string input, dtype, compress = "lz4", work;
  std::vector<int64_t> dims, bricks{16, 32, 64, 128, 256};
  std::vector<double> spacing;
  int64_t synthetic = 512, ghost = 1;
  int threads = 0;
  bool big_endian = false;
};

// A uint8 ball with a radial ramp, shells and a little noise, made on the fly: a volume with
// empty space, smooth parts and texture, costing a few integer operations per voxel.
class SyntheticReader : public VolumeReader {
 public:
  explicit SyntheticReader(int64_t n) {
    info_.dims = {n, n, n};
    info_.dtype = DType::U8;
    info_.metadata = {{"synthetic", "ball"}};
  }
  const VolumeInfo& info() const override { return info_; }
  void read_slices(int64_t z0, int64_t nz, void* out) override {
    const int64_t n = info_.dims[0], c = n / 2, R2 = (n * 9 / 20) * (n * 9 / 20);
    auto* p = static_cast<uint8_t*>(out);
    for (int64_t z = z0; z < z0 + nz; ++z)
      for (int64_t y = 0; y < n; ++y)
        for (int64_t x = 0; x < n; ++x) {
          int64_t dx = x - c, dy = y - c, dz = z - c, r2 = dx * dx + dy * dy + dz * dz;
          uint32_t h = uint32_t(x * 73856093) ^ uint32_t(y * 19349663) ^ uint32_t(z * 83492791);
          int v = r2 < R2 ? 40 + int(r2 * 150 / R2) + (((r2 * 16 / R2) & 1) ? 40 : 0) + int(h % 8) : 0;
          *p++ = uint8_t(std::min(v, 255));
        }
  }

 private:
  VolumeInfo info_;
};

long rss_kb() {
  std::ifstream f("/proc/self/statm");
  long total = 0, rss = 0;
  f >> total >> rss;
  return rss * (sysconf(_SC_PAGESIZE) / 1024);
}

std::unique_ptr<VolumeReader> make_reader(const BenchArgs& a) {
  if (a.input.empty()) return std::make_unique<SyntheticReader>(a.synthetic);
  if (a.input.rfind("procedural:", 0) == 0) return std::make_unique<SourceReader>(open_source(a.input));
  RawOptions raw;
  if (!a.dims.empty()) {
    if (a.dims.size() != 3) throw UsageError("--dims: expected X,Y,Z");
    raw.dims = Dims3{a.dims[0], a.dims[1], a.dims[2]};
  }
  if (!a.dtype.empty()) raw.dtype = parse_dtype(a.dtype, "--dtype");
  if (!a.spacing.empty()) {
    if (a.spacing.size() != 3) throw UsageError("--spacing: expected SX,SY,SZ");
    raw.spacing = {a.spacing[0], a.spacing[1], a.spacing[2]};
  }
  raw.big_endian = a.big_endian;
  return open_volume(a.input, raw);
}

// Runs one import in a child; returns its JSON line.
nlohmann::json run_child(const BenchArgs& a, int64_t brick, const std::string& out) {
  int fds[2];
  if (pipe(fds) != 0) throw Error("bench import: pipe failed");
  std::fflush(stdout);
  pid_t pid = fork();
  if (pid < 0) throw Error("bench import: fork failed");
  if (pid == 0) {
    close(fds[0]);
    nlohmann::json j;
    try {
      long before = rss_kb();
      auto reader = make_reader(a);
      ImportOptions o;
      o.brick = brick;
      o.ghost = a.ghost;
      o.compression = a.compress;
      o.threads = a.threads;
      o.progress = false;
      ImportResult r = import_volume(*reader, o, out);
      struct rusage ru {};
      getrusage(RUSAGE_SELF, &ru);
      j = {{"seconds", r.seconds},
           {"input_bytes", r.input_bytes},
           {"output_bytes", r.output_bytes},
           {"bricks", r.bricks},
           {"rss_before_kb", before},
           {"cpu_seconds", double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                               1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec)},
           {"peak_rss_kb", ru.ru_maxrss}};
    } catch (const std::exception& e) {
      j = {{"error", e.what()}};
    }
    std::string s = j.dump();
    size_t off = 0;
    while (off < s.size()) {
      ssize_t w = write(fds[1], s.data() + off, s.size() - off);
      if (w <= 0) _exit(1);
      off += size_t(w);
    }
    _exit(0);
  }
  close(fds[1]);
  std::string s;
  char buf[4096];
  ssize_t r;
  while ((r = read(fds[0], buf, sizeof buf)) > 0) s.append(buf, size_t(r));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (s.empty()) throw Error("bench import: the import for brick " + std::to_string(brick) + " died");
  auto j = nlohmann::json::parse(s);
  if (j.contains("error")) throw Error(j["error"].get<std::string>());
  return j;
}

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

int run_bench(const BenchArgs& a) {
  for (auto b : a.bricks)
    if (b < 16 || b > 256 || (b & (b - 1)))
      throw UsageError("--brick-sizes: " + std::to_string(b) + " is not a power of two in 16..256");
  if (a.input.empty() && (a.synthetic < 1 || a.synthetic > 4096))
    throw UsageError("--synthetic: size must be in 1..4096");
  std::unique_ptr<VolumeReader> probe = make_reader(a);  // validates the input before forking
  VolumeInfo vi = probe->info();
  probe.reset();
  namespace fs = std::filesystem;
  fs::path work = a.work.empty() ? fs::temp_directory_path() : fs::path(a.work);
  nlohmann::json results = nlohmann::json::array();
  for (auto b : a.bricks) {
    std::string out = (work / ("gridleap-bench-import-" + std::to_string(getpid()) + "-" + std::to_string(b) + ".glstore")).string();
    nlohmann::json c;
    try {
      c = run_child(a, b, out);
      Store s(out);
      double overhead = 100.0 * (double(s.stored_voxels()) / double(s.level_voxels()) - 1.0);
      double secs = c["seconds"].get<double>();
      double in_mb = c["input_bytes"].get<double>() / 1e6;
      results.push_back({{"brick", b},
                         {"seconds", secs},
                         {"mb_per_s", secs > 0 ? in_mb / secs : 0.0},
                         {"cpu_seconds", c["cpu_seconds"]},
                         {"peak_rss_mb", c["peak_rss_kb"].get<double>() / 1024.0},
                         {"rss_before_mb", c["rss_before_kb"].get<double>() / 1024.0},
                         {"ghost_overhead_percent", overhead},
                         {"output_bytes", c["output_bytes"]},
                         {"compression_ratio", c["input_bytes"].get<double>() / c["output_bytes"].get<double>()},
                         {"bricks", c["bricks"]},
                         {"levels", s.header().levels.size()}});
    } catch (...) {
      std::error_code ec;
      fs::remove(out, ec);
      throw;
    }
    std::error_code ec;
    fs::remove(out, ec);
  }
  nlohmann::json j{{"bench", "import"},
                   {"input", a.input.empty() ? "synthetic:ball?size=" + std::to_string(a.synthetic) : a.input},
                   {"dims", vi.dims},
                   {"dtype", dtype_name(vi.dtype)},
                   {"input_bytes", uint64_t(vi.dims[0] * vi.dims[1] * vi.dims[2]) * dtype_size(vi.dtype)},
                   {"compression", a.compress},
                   {"ghost", a.ghost},
                   {"threads", a.threads > 0 ? a.threads : int(std::thread::hardware_concurrency())},
                   {"cpu", cpu_model()},
                   {"results", results}};
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}

gridleap::cli::Register reg("bench import", 110, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto* sub = gridleap::cli::bench_group(app)->add_subcommand(
      "import", "Import time, MB/s, peak RSS, ghost overhead and size per disk brick size (JSON)");
  auto a = std::make_shared<BenchArgs>();
  sub->add_option("--input", a->input, "a volume or procedural:NAME?size=N (default: a synthetic ball)");
  sub->add_option("--synthetic", a->synthetic, "edge of the synthetic uint8 volume")->capture_default_str();
  sub->add_option("--brick-sizes", a->bricks, "disk brick sizes")->delimiter(',');
  sub->add_option("--ghost", a->ghost, "ghost voxels")->capture_default_str();
  sub->add_option("--compress", a->compress, "lz4, zstd or none")->capture_default_str();
  sub->add_option("--threads", a->threads, "encode threads (0: all cores)")->capture_default_str();
  sub->add_option("--work", a->work, "folder for the temporary stores (default: the temp folder)");
  sub->add_option("--dims", a->dims, "raw input: X,Y,Z")->delimiter(',');
  sub->add_option("--dtype", a->dtype, "raw input dtype");
  sub->add_option("--spacing", a->spacing, "raw input: SX,SY,SZ")->delimiter(',');
  sub->add_flag("--big-endian", a->big_endian, "raw input is big-endian");
  run = [a] { return run_bench(*a); };
  return sub;
});

}  // namespace
