// gridleap extract SOURCE --level L [--box X0,Y0,Z0,X1,Y1,Z1] -o OUT.raw: one level's voxels,
// native dtype, x fastest, no ghosts; written under a temporary name and renamed.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/command.h"
#include "core/error.h"
#include "store/brick_source.h"

namespace {
using namespace gridleap;

struct ExtractArgs {
  std::string source, out;
  int level = 0;
  std::vector<int64_t> box;
};

int run_extract(const ExtractArgs& a) {
  auto src = open_source(a.source, 256ull << 20);
  const SourceInfo& info = src->info();
  if (a.level < 0 || size_t(a.level) >= info.levels.size())
    throw UsageError("--level: " + std::to_string(a.level) + " out of range (the source has " +
                     std::to_string(info.levels.size()) + " levels, 0.." + std::to_string(info.levels.size() - 1) + ")");
  const Dims3 n = info.levels[a.level].dims;
  Dims3 lo{0, 0, 0}, hi = n;
  if (!a.box.empty()) {
    if (a.box.size() != 6) throw UsageError("--box: expected X0,Y0,Z0,X1,Y1,Z1");
    for (int i = 0; i < 3; ++i) {
      lo[i] = a.box[i];
      hi[i] = a.box[i + 3];
      if (lo[i] < 0 || hi[i] > n[i] || lo[i] >= hi[i])
        throw UsageError("--box: " + std::to_string(lo[i]) + ".." + std::to_string(hi[i]) + " on axis " +
                         "xyz"[i] + " is empty or outside level " + std::to_string(a.level) + " (0.." +
                         std::to_string(n[i]) + ")");
    }
  }
  const size_t vs = dtype_size(info.dtype);
  const size_t slice = size_t((hi[0] - lo[0]) * (hi[1] - lo[1])) * vs;
  // About 64 MiB per read, so a whole large level streams through.
  const int64_t step = std::max<int64_t>(1, int64_t((64ull << 20) / std::max<size_t>(slice, 1)));
  std::string tmp = a.out + "." + std::to_string(::getpid()) + ".partial";
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error(a.out + ": cannot create: " + std::strerror(errno));
  try {
    std::vector<uint8_t> buf;
    for (int64_t z = lo[2]; z < hi[2]; z += step) {
      int64_t z1 = std::min(hi[2], z + step);
      buf.resize(slice * size_t(z1 - z));
      src->read_box(a.level, {lo[0], lo[1], z}, {hi[0], hi[1], z1}, buf.data());
      size_t off = 0;
      while (off < buf.size()) {
        ssize_t w = ::write(fd, buf.data() + off, buf.size() - off);
        if (w < 0 && errno == EINTR) continue;
        if (w < 0) throw Error(a.out + ": write failed: " + std::strerror(errno));
        off += size_t(w);
      }
    }
    if (::fsync(fd) != 0) throw Error(a.out + ": fsync failed: " + std::strerror(errno));
    ::close(fd);
    fd = -1;
    if (::rename(tmp.c_str(), a.out.c_str()) != 0) throw Error(a.out + ": cannot rename: " + std::strerror(errno));
  } catch (...) {
    if (fd >= 0) ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  nlohmann::json j{{"output", a.out},
                   {"level", a.level},
                   {"box", {lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]}},
                   {"dims", {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}},
                   {"dtype", dtype_name(info.dtype)},
                   {"bytes", slice * size_t(hi[2] - lo[2])}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

gridleap::cli::Register reg("extract", 30, [](CLI::App& app, gridleap::cli::Runner& run) {
  auto* sub = app.add_subcommand("extract", "Write one level (or a box of it) as raw voxels, x fastest");
  auto a = std::make_shared<ExtractArgs>();
  sub->add_option("source", a->source, "STORE.glstore, an OME-Zarr (?c=N&t=N) or procedural:NAME?size=N")->required();
  sub->add_option("--level", a->level, "level of detail (0 = full resolution)")->required();
  sub->add_option("--box", a->box, "half-open box X0,Y0,Z0,X1,Y1,Z1 in that level's voxels")->delimiter(',');
  sub->add_option("-o,--output", a->out, "output raw file")->required();
  run = [a] { return run_extract(*a); };
  return sub;
});

}  // namespace
