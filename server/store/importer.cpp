#include "store/importer.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <limits>
#include <memory>

#include "core/error.h"
#include "core/progress.h"
#include "core/thread_pool.h"
#include "store/downsample.h"
#include "store/import_temp.h"
#include "store/store_format.h"

namespace gridleap {

using namespace store;

namespace {

template <class T>
void minmax_t(const T* p, size_t n, double& lo, double& hi) {
  T mn = std::numeric_limits<T>::max(), mx = std::numeric_limits<T>::lowest();
  bool any = false;
  for (size_t i = 0; i < n; ++i) {
    T v = p[i];
    if constexpr (std::is_floating_point_v<T>)
      if (std::isnan(v)) continue;
    mn = std::min(mn, v);
    mx = std::max(mx, v);
    any = true;
  }
  lo = any ? double(mn) : 0;
  hi = any ? double(mx) : 0;
}

void minmax(DType t, const void* p, size_t n, double& lo, double& hi) {
  switch (t) {
    case DType::U8: return minmax_t(static_cast<const uint8_t*>(p), n, lo, hi);
    case DType::U16: return minmax_t(static_cast<const uint16_t*>(p), n, lo, hi);
    case DType::I16: return minmax_t(static_cast<const int16_t*>(p), n, lo, hi);
    case DType::F32: return minmax_t(static_cast<const float*>(p), n, lo, hi);
  }
}

// The temporary output file; removed unless commit() renamed it.
class OutFile {
 public:
  OutFile(const std::string& final_path) : final_(final_path), tmp_(import_temp_path(final_path)) {
    fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error(final_ + ": cannot create " + tmp_ + ": " + std::strerror(errno));
  }
  ~OutFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(tmp_.c_str());
  }
  void pwrite_all(const void* buf, size_t n, uint64_t off) {
    auto* p = static_cast<const uint8_t*>(buf);
    while (n > 0) {
      ssize_t r = ::pwrite(fd_, p, n, off_t(off));
      if (r < 0) {
        if (errno == EINTR) continue;
        throw Error(final_ + ": write failed: " + std::strerror(errno));
      }
      p += r;
      n -= size_t(r);
      off += uint64_t(r);
    }
  }
  uint64_t append(const void* buf, size_t n) {
    uint64_t at = end_;
    pwrite_all(buf, n, at);
    end_ += n;
    return at;
  }
  uint64_t end() const { return end_; }
  void set_end(uint64_t e) { end_ = e; }
  void commit() {
    if (::fsync(fd_) != 0) throw Error(final_ + ": fsync failed: " + std::strerror(errno));
    ::close(fd_);
    fd_ = -1;
    if (::rename(tmp_.c_str(), final_.c_str()) != 0)
      throw Error(final_ + ": cannot rename " + tmp_ + ": " + std::strerror(errno));
    committed_ = true;
    // The rename itself survives a crash only once its directory is on disk.
    std::string dir = std::filesystem::path(final_).parent_path().string();
    int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
      ::fsync(dfd);
      ::close(dfd);
    }
  }

 private:
  std::string final_, tmp_;
  int fd_ = -1;
  uint64_t end_ = 0;
  bool committed_ = false;
};

struct Context {
  Header header;
  size_t vs = 1;
  OutFile* out = nullptr;
  ThreadPool* pool = nullptr;  // null: encode on the calling thread
  int workers = 1;
  Progress* progress = nullptr;
  std::vector<IndexEntry> entries;
  std::vector<size_t> level_first;
  // Per worker: the cut brick and its compressed form at full bound. Shared by the levels,
  // whose brick rows are encoded one at a time.
  std::vector<std::vector<uint8_t>> raw, packed;
};

// Receives the z-slices of one level in order, cuts and encodes its disk bricks one brick row
// (B slices plus ghosts) at a time and feeds the next level its downsampled slices. It keeps
// B + 2G slices of its level, so the cascade holds about one slab of bricks per level.
class LevelStream {
 public:
  LevelStream(Context& ctx, int level, LevelStream* next) : ctx_(ctx), level_(level), next_(next) {
    const LevelDesc& d = ctx.header.levels[level];
    n_ = d.dims;
    B_ = ctx.header.brick;
    G_ = ctx.header.ghost;
    grid_ = brick_grid(n_, B_);
    slice_bytes_ = size_t(n_[0] * n_[1]) * ctx.vs;
    if (next_) {
      const LevelDesc& c = ctx.header.levels[level + 1];
      hx_ = c.halved[0];
      hy_ = c.halved[1];
      hz_ = c.halved[2];
      coarse_.resize(size_t(c.dims[0] * c.dims[1]) * ctx.vs);
    }
    size_t nb = size_t(grid_[0] * grid_[1]);
    comp_.resize(nb);
    range_.resize(nb);
  }

  // A buffer for the next slice; push() takes it.
  std::vector<uint8_t> acquire() {
    if (free_.empty()) return std::vector<uint8_t>(slice_bytes_);
    auto v = std::move(free_.back());
    free_.pop_back();
    return v;
  }

  void push(std::vector<uint8_t> slice) {
    GL_CHECK(slice.size() == slice_bytes_ && next_z_ < n_[2]);
    int64_t z = next_z_++;
    if (next_) {
      if (!hz_) {
        forward(slice.data(), nullptr);
      } else if (z % 2 == 0) {
        pending_.assign(slice.begin(), slice.end());
        has_pending_ = true;
      } else {
        forward(pending_.data(), slice.data());
        has_pending_ = false;
      }
    }
    ring_.push_back(std::move(slice));
    while (next_row_ < grid_[2] && next_z_ >= std::min((next_row_ + 1) * B_ + G_, n_[2])) emit_row();
  }

  void finish() {
    GL_CHECK(next_z_ == n_[2]);
    if (next_ && has_pending_) {
      forward(pending_.data(), nullptr);
      has_pending_ = false;
    }
    while (next_row_ < grid_[2]) emit_row();
    ring_.clear();
    free_.clear();
    if (next_) next_->finish();
  }

 private:
  void forward(const void* a, const void* b) {
    downsample_slice(ctx_.header.vol.dtype, a, b, n_[0], n_[1], hx_, hy_, coarse_.data());
    auto s = next_->acquire();
    std::memcpy(s.data(), coarse_.data(), s.size());
    next_->push(std::move(s));
  }

  const uint8_t* slice(int64_t z) const {
    z = std::clamp(z, int64_t(0), n_[2] - 1);
    GL_CHECK(z >= ring_base_ && z < ring_base_ + int64_t(ring_.size()));
    return ring_[size_t(z - ring_base_)].data();
  }

  // Stored voxels of disk brick (bx, by, next_row_) into out, clamping ghosts to the level.
  void cut(int64_t bx, int64_t by, std::vector<uint8_t>& out, Dims3& sd) const {
    const size_t vs = ctx_.vs;
    Dims3 p{bx, by, next_row_};
    for (int a = 0; a < 3; ++a) sd[a] = brick_extent(n_[a], B_, p[a]) + 2 * G_;
    out.resize(size_t(sd[0] * sd[1] * sd[2]) * vs);
    const int64_t x0 = bx * B_ - G_, y0 = by * B_ - G_, z0 = next_row_ * B_ - G_;
    // The part of a row inside the level is one memcpy; clamped ghosts are copied one by one.
    const int64_t in_lo = std::max<int64_t>(0, -x0), in_hi = std::min<int64_t>(sd[0], n_[0] - x0);
    uint8_t* d = out.data();
    for (int64_t k = 0; k < sd[2]; ++k) {
      const uint8_t* s = slice(z0 + k);
      for (int64_t j = 0; j < sd[1]; ++j) {
        int64_t y = std::clamp(y0 + j, int64_t(0), n_[1] - 1);
        const uint8_t* row = s + size_t(y * n_[0]) * vs;
        for (int64_t i = 0; i < in_lo; ++i) std::memcpy(d + size_t(i) * vs, row, vs);
        std::memcpy(d + size_t(in_lo) * vs, row + size_t(x0 + in_lo) * vs, size_t(in_hi - in_lo) * vs);
        for (int64_t i = in_hi; i < sd[0]; ++i) std::memcpy(d + size_t(i) * vs, row + size_t(n_[0] - 1) * vs, vs);
        d += size_t(sd[0]) * vs;
      }
    }
  }

  void emit_row() {
    const size_t nb = size_t(grid_[0] * grid_[1]);
    const Codec codec = ctx_.header.codec;
    const DType dt = ctx_.header.vol.dtype;
    auto work = [&](size_t w) {
      for (size_t i = w; i < nb; i += size_t(ctx_.workers)) {
        Dims3 sd;
        std::vector<uint8_t>& raw = ctx_.raw[w];
        cut(int64_t(i % size_t(grid_[0])), int64_t(i / size_t(grid_[0])), raw, sd);
        minmax(dt, raw.data(), size_t(sd[0] * sd[1] * sd[2]), range_[i][0], range_[i][1]);
        compress(codec, raw.data(), raw.size(), ctx_.packed[w]);
        // A row of compressed bricks holds what they need, not the bound; the buffers are
        // reused from row to row.
        comp_[i].assign(ctx_.packed[w].begin(), ctx_.packed[w].end());
      }
    };
    if (ctx_.pool)
      ctx_.pool->parallel_for(size_t(ctx_.workers), work);
    else
      work(0);
    for (size_t i = 0; i < nb; ++i) {
      Dims3 p{int64_t(i % size_t(grid_[0])), int64_t(i / size_t(grid_[0])), next_row_};
      IndexEntry& e = ctx_.entries[ctx_.level_first[level_] + size_t((p[2] * grid_[1] + p[1]) * grid_[0] + p[0])];
      e.level = uint32_t(level_);
      e.pos = {uint32_t(p[0]), uint32_t(p[1]), uint32_t(p[2])};
      if (comp_[i].size() > std::numeric_limits<uint32_t>::max())
        throw Error("brick too large for the index");
      e.csize = uint32_t(comp_[i].size());
      e.crc = crc32_of(comp_[i].data(), comp_[i].size());
      e.vmin = range_[i][0];
      e.vmax = range_[i][1];
      e.offset = ctx_.out->append(comp_[i].data(), comp_[i].size());
    }
    if (ctx_.progress) ctx_.progress->add(nb);
    ++next_row_;
    // Slices below the next row's lower ghost are done with.
    int64_t keep_from = std::max<int64_t>(0, next_row_ * B_ - G_);
    while (!ring_.empty() && ring_base_ < keep_from) {
      free_.push_back(std::move(ring_.front()));
      ring_.pop_front();
      ++ring_base_;
    }
  }

  Context& ctx_;
  int level_;
  LevelStream* next_;
  Dims3 n_{}, grid_{};
  int64_t B_ = 64, G_ = 1;
  size_t slice_bytes_ = 0;
  bool hx_ = false, hy_ = false, hz_ = false;
  std::deque<std::vector<uint8_t>> ring_;
  std::vector<std::vector<uint8_t>> free_;
  int64_t ring_base_ = 0, next_z_ = 0, next_row_ = 0;
  std::vector<uint8_t> pending_, coarse_;
  bool has_pending_ = false;
  std::vector<std::vector<uint8_t>> comp_;
  std::vector<std::array<double, 2>> range_;
};

}  // namespace

int remove_stale_import_temps(const std::string& out_path) {
  namespace fs = std::filesystem;
  fs::path out(out_path);
  fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  const std::string prefix = out.filename().string() + ".", suffix = ".partial";
  std::error_code ec;
  int removed = 0;
  for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    std::string n = it->path().filename().string();
    if (n.size() <= prefix.size() + suffix.size() || n.compare(0, prefix.size(), prefix) != 0 ||
        n.compare(n.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    std::string digits = n.substr(prefix.size(), n.size() - prefix.size() - suffix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    pid_t pid = pid_t(std::stol(digits));
    bool alive = pid != ::getpid() && (::kill(pid, 0) == 0 || errno == EPERM);
    if (!alive && ::unlink(it->path().c_str()) == 0) ++removed;
  }
  return removed;
}

ImportResult import_volume(VolumeReader& reader, const ImportOptions& opts, const std::string& out_path) {
  auto t0 = std::chrono::steady_clock::now();
  const VolumeInfo& vi = reader.info();
  if (opts.brick < 16 || opts.brick > 256 || (opts.brick & (opts.brick - 1)))
    throw UsageError("--brick: " + std::to_string(opts.brick) + " is not a power of two in 16..256");
  if (opts.ghost < 0 || opts.ghost > 16)
    throw UsageError("--ghost: " + std::to_string(opts.ghost) + " is not in 0..16");
  if (opts.threads < 0) throw UsageError("--threads: must be at least 0");
  for (auto d : vi.dims)
    if (d < 1) throw Error(out_path + ": input dims must be positive");
  for (auto s : vi.spacing)
    if (!(s > 0) || !std::isfinite(s)) throw Error(out_path + ": input spacing must be positive");

  Context ctx;
  ctx.header.vol = vi;
  ctx.header.brick = opts.brick;
  ctx.header.ghost = opts.ghost;
  ctx.header.codec = parse_codec(opts.compression);
  ctx.header.levels = compute_levels(vi.dims, vi.spacing, opts.brick);
  ctx.vs = dtype_size(vi.dtype);
  size_t total = 0;
  for (auto& l : ctx.header.levels) {
    ctx.level_first.push_back(total);
    total += size_t(brick_count(l.dims, opts.brick));
  }
  ctx.entries.resize(total);
  int threads = opts.threads > 0 ? opts.threads : int(std::max(1u, std::thread::hardware_concurrency()));
  std::unique_ptr<ThreadPool> pool;
  if (threads > 1) pool = std::make_unique<ThreadPool>(threads - 1);
  ctx.pool = pool.get();
  ctx.workers = threads;
  ctx.raw.resize(size_t(threads));
  ctx.packed.resize(size_t(threads));

  remove_stale_import_temps(out_path);
  OutFile out(out_path);
  ctx.out = &out;
  // The header is written last (the value range is known only then) into space reserved here;
  // only numbers change, so a generous margin always fits.
  ctx.header.vol.value_range = {-std::numeric_limits<double>::max(), -std::numeric_limits<double>::max()};
  const size_t header_cap = header_to_json(ctx.header).size() + 256;
  out.set_end(kPreludeBytes + header_cap);

  Progress progress("import " + out_path, total, opts.progress);
  ctx.progress = &progress;
  std::vector<std::unique_ptr<LevelStream>> streams(ctx.header.levels.size());
  for (size_t L = streams.size(); L-- > 0;)
    streams[L] = std::make_unique<LevelStream>(ctx, int(L), L + 1 < streams.size() ? streams[L + 1].get() : nullptr);
  for (int64_t z = 0; z < vi.dims[2]; ++z) {
    auto s = streams[0]->acquire();
    reader.read_slices(z, 1, s.data());
    streams[0]->push(std::move(s));
  }
  streams[0]->finish();
  streams.clear();
  progress.finish();

  std::array<double, 2> vr{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  const size_t level0_bricks = ctx.level_first.size() > 1 ? ctx.level_first[1] : total;
  for (size_t i = 0; i < level0_bricks; ++i) {
    vr[0] = std::min(vr[0], ctx.entries[i].vmin);
    vr[1] = std::max(vr[1], ctx.entries[i].vmax);
  }
  ctx.header.vol.value_range = vr;
  std::string htext = header_to_json(ctx.header);
  GL_CHECK(htext.size() <= header_cap);
  htext.resize(header_cap, ' ');

  std::vector<uint8_t> index(total * kEntryBytes);
  for (size_t i = 0; i < total; ++i) encode_entry(ctx.entries[i], &index[i * kEntryBytes]);
  Footer f;
  f.index_offset = out.append(index.data(), index.size());
  f.entries = total;
  f.index_crc = crc32_of(index.data(), index.size());
  f.header_crc = crc32_of(htext.data(), htext.size());
  uint8_t fbuf[kFooterBytes];
  encode_footer(f, fbuf);
  out.append(fbuf, kFooterBytes);
  uint8_t prelude[kPreludeBytes];
  std::memcpy(prelude, kMagic, 8);
  uint32_t version = kVersion, cap32 = uint32_t(header_cap);
  std::memcpy(prelude + 8, &version, 4);
  std::memcpy(prelude + 12, &cap32, 4);
  out.pwrite_all(prelude, kPreludeBytes, 0);
  out.pwrite_all(htext.data(), htext.size(), kPreludeBytes);
  ImportResult r;
  r.output_bytes = out.end();
  out.commit();
  r.input_bytes = uint64_t(vi.dims[0] * vi.dims[1] * vi.dims[2]) * ctx.vs;
  r.bricks = total;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace gridleap
