#include "store/store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "store/chunk_cache.h"
#include "store/object_store.h"

namespace gridleap {

using namespace store;

namespace {

std::string dims_str(const Dims3& d) {
  return std::to_string(d[0]) + "," + std::to_string(d[1]) + "," + std::to_string(d[2]);
}

uint64_t now_ns() {
  return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::steady_clock::now().time_since_epoch())
                      .count());
}

}  // namespace

Store::Store(const std::string& path) : path_(path) {
  if (path.find("://") == std::string::npos) {
    // A local file keeps the messages of open(2): missing, unreadable, a directory.
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw Error(path + ": cannot open store: " + std::strerror(errno));
    struct stat st {};
    bool dir = ::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode);
    ::close(fd);
    if (dir) throw Error(path + ": is a directory, not a store");
  }
  obj_ = open_object_store(path);
  auto read = [&](uint64_t off, uint64_t n) { return obj_->get_range("", off, n); };
  file_bytes_ = obj_->size("");
  if (file_bytes_ < kPreludeBytes + kFooterBytes)
    throw Error(path + ": truncated or not a gridleap store (" + std::to_string(file_bytes_) +
                " bytes)");
  std::vector<uint8_t> prelude = read(0, kPreludeBytes);
  if (std::memcmp(prelude.data(), kMagic, 8) != 0) throw Error(path + ": not a gridleap store (bad magic)");
  uint32_t version, header_cap;
  std::memcpy(&version, prelude.data() + 8, 4);
  std::memcpy(&header_cap, prelude.data() + 12, 4);
  if (version != kVersion)
    throw Error(path + ": unsupported store version " + std::to_string(version) + " (this build reads " +
                std::to_string(kVersion) + ")");
  std::vector<uint8_t> fbuf = read(file_bytes_ - kFooterBytes, kFooterBytes);
  Footer f;
  if (!decode_footer(fbuf.data(), f))
    throw Error(path + ": truncated store (no footer; the index is missing or cut off)");
  if (kPreludeBytes + header_cap > f.index_offset ||
      f.index_offset + f.entries * kEntryBytes + kFooterBytes != file_bytes_)
    throw Error(path + ": truncated or corrupt index (footer does not match the file size)");
  std::vector<uint8_t> hbytes = read(kPreludeBytes, header_cap);
  std::string htext(hbytes.begin(), hbytes.end());
  if (crc32_of(htext.data(), htext.size()) != f.header_crc)
    throw Error(path + ": header checksum mismatch");
  header_ = header_from_json(htext, path);
  std::vector<uint8_t> ibuf = read(f.index_offset, f.entries * kEntryBytes);
  if (crc32_of(ibuf.data(), ibuf.size()) != f.index_crc) throw Error(path + ": index checksum mismatch");
  // The index lists every brick of every level, level by level, x fastest within a level.
  uint64_t expected = 0;
  for (auto& l : header_.levels) {
    level_first_.push_back(size_t(expected));
    expected += uint64_t(brick_count(l.dims, header_.brick));
  }
  if (expected != f.entries)
    throw Error(path + ": index has " + std::to_string(f.entries) + " bricks, the header implies " +
                std::to_string(expected));
  entries_.resize(f.entries);
  for (size_t i = 0; i < entries_.size(); ++i) entries_[i] = decode_entry(&ibuf[i * kEntryBytes]);
  for (size_t L = 0; L < header_.levels.size(); ++L) {
    Dims3 g = grid(int(L));
    size_t i = level_first_[L];
    for (int64_t z = 0; z < g[2]; ++z)
      for (int64_t y = 0; y < g[1]; ++y)
        for (int64_t x = 0; x < g[0]; ++x, ++i) {
          auto& e = entries_[i];
          if (e.level != L || e.pos[0] != x || e.pos[1] != y || e.pos[2] != z ||
              e.offset < kPreludeBytes + header_cap || e.offset + e.csize > f.index_offset)
            throw Error(path + ": corrupt index entry " + std::to_string(i));
        }
  }
  by_offset_.resize(entries_.size());
  for (size_t i = 0; i < by_offset_.size(); ++i) by_offset_[i] = i;
  std::sort(by_offset_.begin(), by_offset_.end(),
            [&](size_t a, size_t b) { return entries_[a].offset < entries_[b].offset; });
  // Bricks fetched from afar may be kept on local disk, keyed by what tells this file's
  // version: its size and the checksums of its header and index.
  std::string fingerprint = obj_->url("") + "|" + std::to_string(file_bytes_) + "|" + std::to_string(f.header_crc) +
                            "|" + std::to_string(f.index_crc);
  obj_ = with_chunk_cache(std::move(obj_), DiskChunkCache::from_env(), fingerprint);
}

std::vector<size_t> Store::fill_gaps(std::vector<size_t> idx, uint64_t gap) const {
  auto off = [&](size_t i) { return entries_[i].offset; };
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return off(a) < off(b); });
  std::vector<size_t> out;
  for (size_t k = 0; k < idx.size(); ++k) {
    if (k > 0) {
      uint64_t end = off(idx[k - 1]) + entries_[idx[k - 1]].csize, next = off(idx[k]);
      if (next > end && next - end <= gap)
        for (auto it = std::lower_bound(by_offset_.begin(), by_offset_.end(), end,
                                        [&](size_t i, uint64_t o) { return off(i) < o; });
             it != by_offset_.end() && off(*it) < next; ++it)
          out.push_back(*it);
    }
    out.push_back(idx[k]);
  }
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

Store::~Store() = default;

bool Store::remote() const { return is_remote_url(path_); }

TransportStats Store::transport_stats() const { return obj_->stats(); }

size_t Store::entry_index(int level, const Dims3& pos) const {
  GL_CHECK(level >= 0 && size_t(level) < header_.levels.size());
  Dims3 g = grid(level);
  GL_CHECK(pos[0] >= 0 && pos[1] >= 0 && pos[2] >= 0 && pos[0] < g[0] && pos[1] < g[1] && pos[2] < g[2]);
  return level_first_[level] + size_t((pos[2] * g[1] + pos[1]) * g[0] + pos[0]);
}

Dims3 Store::stored_dims(int level, const Dims3& pos) const {
  const Dims3& n = header_.levels[level].dims;
  Dims3 d;
  for (int a = 0; a < 3; ++a) d[a] = brick_extent(n[a], header_.brick, pos[a]) + 2 * header_.ghost;
  return d;
}

uint64_t Store::stored_voxels() const {
  uint64_t s = 0;
  for (auto& e : entries_) {
    Dims3 d = stored_dims(int(e.level), {e.pos[0], e.pos[1], e.pos[2]});
    s += uint64_t(d[0] * d[1] * d[2]);
  }
  return s;
}

uint64_t Store::level_voxels() const {
  uint64_t s = 0;
  for (auto& l : header_.levels) s += uint64_t(l.dims[0] * l.dims[1] * l.dims[2]);
  return s;
}

std::vector<uint8_t> Store::decode_brick(size_t index, const std::vector<uint8_t>& comp) const {
  const IndexEntry& e = entries_.at(index);
  Dims3 sd = stored_dims(int(e.level), {e.pos[0], e.pos[1], e.pos[2]});
  size_t raw = size_t(sd[0] * sd[1] * sd[2]) * dtype_size(header_.vol.dtype);
  auto where = [&] {
    return path_ + ": brick (level " + std::to_string(e.level) + ", " + std::to_string(e.pos[0]) +
           "," + std::to_string(e.pos[1]) + "," + std::to_string(e.pos[2]) + ")";
  };
  uint64_t t0 = now_ns();
  if (crc32_of(comp.data(), comp.size()) != e.crc) throw Error(where() + " checksum mismatch");
  std::vector<uint8_t> out(raw);
  if (!decompress(header_.codec, comp.data(), comp.size(), out.data(), raw))
    throw Error(where() + " does not decode");
  dec_ns_ += now_ns() - t0;
  return out;
}

std::vector<uint8_t> Store::read_brick(size_t index) const {
  const IndexEntry& e = entries_.at(index);
  uint64_t t0 = now_ns();
  std::vector<uint8_t> comp = obj_->get_range("", e.offset, e.csize);
  io_ns_ += now_ns() - t0;
  return decode_brick(index, comp);
}

std::vector<std::vector<uint8_t>> Store::read_bricks(const std::vector<size_t>& indices) const {
  std::vector<ObjectStore::Range> ranges;
  for (size_t i : indices) ranges.push_back({entries_.at(i).offset, entries_.at(i).csize});
  uint64_t t0 = now_ns();
  // Only bricks stored back to back share a request: a gap may hold a brick that another
  // thread is fetching (the caller chose which neighbours to bring along, fill_gaps).
  auto comp = obj_->get_ranges("", ranges, 0);
  io_ns_ += now_ns() - t0;
  std::vector<std::vector<uint8_t>> out;
  for (size_t k = 0; k < indices.size(); ++k) out.push_back(decode_brick(indices[k], comp[k]));
  return out;
}

// ---------------------------------------------------------------------------------------------

StoreSource::StoreSource(const std::string& path, uint64_t cache_bytes)
    : store_(path), cache_(cache_bytes) {
  const Header& h = store_.header();
  static_cast<VolumeInfo&>(info_) = h.vol;
  info_.id = std::filesystem::path(path).stem().string();
  info_.spec = path;
  info_.levels = h.levels;
  info_.disk_brick = h.brick;
  info_.ghost = h.ghost;
  info_.compression = codec_name(h.codec);
  info_.file_bytes = store_.file_bytes();
}

HostCache::Value StoreSource::disk_brick(int level, const Dims3& pos) {
  size_t idx = store_.entry_index(level, pos);
  return cache_.get(idx, [&] { return std::make_shared<const std::vector<uint8_t>>(store_.read_brick(idx)); });
}

CacheStats StoreSource::cache_stats() const {
  CacheStats s = cache_.stats();
  s.io_ms = store_.io_ms();
  s.decompress_ms = store_.decompress_ms();
  TransportStats t = store_.transport_stats();
  s.fetch_requests = t.requests;
  s.fetch_bytes = t.bytes;
  s.fetch_retries = t.retries;
  s.fetch_ms = t.latency_ms;

  return s;
}

void StoreSource::prefetch(int level, const std::vector<Dims3>& bricks) {
  // Over a network a round trip costs more than the bytes: the disk bricks not yet cached are
  // fetched together (neighbours coalesced, the rest in parallel). Local files need no help.
  if (!store_.remote()) return;
  std::vector<size_t> missing;
  for (const Dims3& p : bricks) {
    size_t idx = store_.entry_index(level, p);
    if (!cache_.contains(idx)) missing.push_back(idx);
  }
  if (missing.size() < 2) return;
  missing = store_.fill_gaps(missing, ObjectStore::kCoalesceGap);
  cache_.load_many(std::vector<uint64_t>(missing.begin(), missing.end()), [&](const std::vector<uint64_t>& keys) {
    auto decoded = store_.read_bricks(std::vector<size_t>(keys.begin(), keys.end()));
    std::vector<HostCache::Value> v;
    for (auto& d : decoded) v.push_back(std::make_shared<const std::vector<uint8_t>>(std::move(d)));
    return v;
  });
}

void StoreSource::check_render_brick(int level, const Dims3& brick, int b, int g) const {
  if (level < 0 || size_t(level) >= info_.levels.size())
    throw UsageError(store_.path() + ": level " + std::to_string(level) + " out of range (store has " +
                     std::to_string(info_.levels.size()) + " levels)");
  // b <= B is the rebricking case; larger render bricks are assembled from several disk bricks.
  if (b < 1 || b > 1024) throw UsageError(store_.path() + ": render brick " + std::to_string(b) + " not in 1..1024");
  if (g < 0 || g > 16) throw UsageError(store_.path() + ": ghost " + std::to_string(g) + " out of range");
  Dims3 gr = brick_grid(info_.levels[level].dims, b);
  for (int a = 0; a < 3; ++a)
    if (brick[a] < 0 || brick[a] >= gr[a])
      throw UsageError(store_.path() + ": render brick " + dims_str(brick) + " outside level " +
                       std::to_string(level) + " grid " + dims_str(gr));
}

namespace {
// Where each output voxel along one axis comes from: which disk brick and which stored voxel.
struct AxisMap {
  std::vector<int64_t> db, local;
  std::vector<int64_t> distinct;  // sorted distinct disk bricks
};

AxisMap map_axis(int64_t lo, int64_t len, int64_t n, int64_t B, int64_t G, int64_t home) {
  AxisMap m;
  m.db.resize(len);
  m.local.resize(len);
  int64_t home_lo = home * B - G, home_hi = home * B + brick_extent(n, B, home) + G;
  for (int64_t i = 0; i < len; ++i) {
    int64_t c = std::clamp(lo + i, int64_t(0), n - 1);
    if (c >= home_lo && c < home_hi) {
      m.db[i] = home;
      m.local[i] = c - home_lo;
    } else {
      m.db[i] = c / B;
      m.local[i] = c - m.db[i] * B + G;
    }
  }
  m.distinct = m.db;
  std::sort(m.distinct.begin(), m.distinct.end());
  m.distinct.erase(std::unique(m.distinct.begin(), m.distinct.end()), m.distinct.end());
  return m;
}

size_t slot_of(const AxisMap& m, int64_t d) {
  return size_t(std::lower_bound(m.distinct.begin(), m.distinct.end(), d) - m.distinct.begin());
}
}  // namespace

void StoreSource::read_brick(int level, const Dims3& brick, int b, int g, void* out) {
  check_render_brick(level, brick, b, g);
  const Dims3& n = info_.levels[level].dims;
  const int64_t B = info_.disk_brick, G = info_.ghost, len = b + 2 * g;
  const size_t vs = dtype_size(info_.dtype);
  AxisMap m[3];
  for (int a = 0; a < 3; ++a) {
    int64_t home = std::min(brick[a] * b / B, brick_grid(n, B)[a] - 1);
    m[a] = map_axis(brick[a] * b - g, len, n[a], B, G, home);
  }
  // Hold every disk brick the render brick touches (usually one, up to 8 at corners).
  std::vector<HostCache::Value> held(m[0].distinct.size() * m[1].distinct.size() * m[2].distinct.size());
  std::vector<Dims3> held_dims(held.size());
  if (held.size() > 1) {
    std::vector<Dims3> touched;
    for (int64_t z : m[2].distinct)
      for (int64_t y : m[1].distinct)
        for (int64_t x : m[0].distinct) touched.push_back({x, y, z});
    prefetch(level, touched);
  }
  for (size_t z = 0; z < m[2].distinct.size(); ++z)
    for (size_t y = 0; y < m[1].distinct.size(); ++y)
      for (size_t x = 0; x < m[0].distinct.size(); ++x) {
        Dims3 p{m[0].distinct[x], m[1].distinct[y], m[2].distinct[z]};
        size_t s = (z * m[1].distinct.size() + y) * m[0].distinct.size() + x;
        held[s] = disk_brick(level, p);
        held_dims[s] = store_.stored_dims(level, p);
      }
  // A row's runs of consecutive stored voxels within one disk brick, the same for every row:
  // each becomes one memcpy (found once, not per row: a loader spent a quarter of its time here).
  struct Run {
    int64_t i, n, local;
    size_t slot;
  };
  std::vector<Run> runs;
  for (int64_t i = 0; i < len;) {
    int64_t e = i + 1;
    while (e < len && m[0].db[e] == m[0].db[i] && m[0].local[e] == m[0].local[e - 1] + 1) ++e;
    runs.push_back({i, e - i, m[0].local[i], slot_of(m[0], m[0].db[i])});
    i = e;
  }
  auto* dst = static_cast<uint8_t*>(out);
  const size_t nx = m[0].distinct.size(), ny = m[1].distinct.size();
  for (int64_t k = 0; k < len; ++k) {
    size_t sz = slot_of(m[2], m[2].db[k]);
    for (int64_t j = 0; j < len; ++j) {
      size_t sy = slot_of(m[1], m[1].db[j]);
      uint8_t* row = dst + size_t((k * len + j) * len) * vs;
      for (const Run& r : runs) {
        size_t s = (sz * ny + sy) * nx + r.slot;
        const Dims3& sd = held_dims[s];
        size_t src = size_t((m[2].local[k] * sd[1] + m[1].local[j]) * sd[0] + r.local);
        std::memcpy(row + size_t(r.i) * vs, held[s]->data() + src * vs, size_t(r.n) * vs);
      }
    }
  }
}

void StoreSource::fetch_ahead(const std::vector<std::pair<int, Dims3>>& bricks, int b, int g) {
  if (!store_.remote()) return;
  std::map<int, std::set<std::array<int64_t, 3>>> want;  // level -> disk bricks, each once
  // At most a quarter of the cache (most wanted first): more would evict what the list needs.
  const uint64_t B = uint64_t(info_.disk_brick + 2 * info_.ghost);
  const uint64_t disk_bytes = B * B * B * dtype_size(info_.dtype), budget = cache_.stats().capacity / 4;
  uint64_t bytes = 0;
  for (const auto& [level, brick] : bricks) {
    if (bytes >= budget) break;
    try {
      check_render_brick(level, brick, b, g);
    } catch (const UsageError&) {
      continue;  // the read reports it
    }
    const Dims3& n = info_.levels[level].dims;
    const int64_t B = info_.disk_brick, G = info_.ghost;
    AxisMap m[3];
    for (int a = 0; a < 3; ++a) {
      int64_t home = std::min(brick[a] * b / B, brick_grid(n, B)[a] - 1);
      m[a] = map_axis(brick[a] * b - g, b + 2 * g, n[a], B, G, home);
    }
    for (int64_t z : m[2].distinct)
      for (int64_t y : m[1].distinct)
        for (int64_t x : m[0].distinct) bytes += want[level].insert({x, y, z}).second ? disk_bytes : 0;
  }
  for (const auto& [level, set] : want) {
    std::vector<Dims3> disk;
    for (const auto& p : set) disk.push_back({p[0], p[1], p[2]});
    prefetch(level, disk);
  }
}

std::optional<std::array<double, 2>> StoreSource::brick_range(int level, const Dims3& brick, int b,
                                                              int g) {
  check_render_brick(level, brick, b, g);
  const Dims3& n = info_.levels[level].dims;
  const int64_t B = info_.disk_brick, G = info_.ghost;
  Dims3 clo, chi, home;
  bool inside_home = true;
  for (int a = 0; a < 3; ++a) {
    clo[a] = std::max<int64_t>(brick[a] * b - g, 0);
    chi[a] = std::min<int64_t>(brick[a] * b + b + g, n[a]);
    home[a] = brick[a] * b / B;
    if (clo[a] < home[a] * B - G || chi[a] > home[a] * B + brick_extent(n[a], B, home[a]) + G)
      inside_home = false;
  }
  if (inside_home) {
    auto& e = store_.entry(level, home);
    return std::array<double, 2>{e.vmin, e.vmax};
  }
  std::array<double, 2> r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (int64_t z = clo[2] / B; z <= (chi[2] - 1) / B; ++z)
    for (int64_t y = clo[1] / B; y <= (chi[1] - 1) / B; ++y)
      for (int64_t x = clo[0] / B; x <= (chi[0] - 1) / B; ++x) {
        auto& e = store_.entry(level, {x, y, z});
        r[0] = std::min(r[0], e.vmin);
        r[1] = std::max(r[1], e.vmax);
      }
  return r;
}

void StoreSource::read_box(int level, const Dims3& lo, const Dims3& hi, void* out) {
  if (level < 0 || size_t(level) >= info_.levels.size())
    throw UsageError(store_.path() + ": level " + std::to_string(level) + " out of range (store has " +
                     std::to_string(info_.levels.size()) + " levels)");
  const Dims3& n = info_.levels[level].dims;
  for (int a = 0; a < 3; ++a)
    if (lo[a] < 0 || hi[a] > n[a] || lo[a] >= hi[a])
      throw UsageError(store_.path() + ": box " + dims_str(lo) + "," + dims_str(hi) +
                       " is empty or outside level " + std::to_string(level) + " dims " + dims_str(n));
  const int64_t B = info_.disk_brick, G = info_.ghost;
  const size_t vs = dtype_size(info_.dtype);
  const int64_t ox = hi[0] - lo[0], oy = hi[1] - lo[1];
  auto* dst = static_cast<uint8_t*>(out);
  // One row of disk bricks at a time, so a large box holds little beyond the cache.
  for (int64_t bz = lo[2] / B; bz <= (hi[2] - 1) / B; ++bz)
    for (int64_t by = lo[1] / B; by <= (hi[1] - 1) / B; ++by) {
      std::vector<Dims3> row;
      for (int64_t bx = lo[0] / B; bx <= (hi[0] - 1) / B; ++bx) row.push_back({bx, by, bz});
      prefetch(level, row);
      for (int64_t bx = lo[0] / B; bx <= (hi[0] - 1) / B; ++bx) {
        Dims3 p{bx, by, bz};
        auto v = disk_brick(level, p);
        Dims3 sd = store_.stored_dims(level, p);
        Dims3 a0, a1;
        for (int a = 0; a < 3; ++a) {
          a0[a] = std::max(lo[a], p[a] * B);
          a1[a] = std::min(hi[a], p[a] * B + B);
        }
        for (int64_t z = a0[2]; z < a1[2]; ++z)
          for (int64_t y = a0[1]; y < a1[1]; ++y) {
            size_t src = size_t(((z - bz * B + G) * sd[1] + (y - by * B + G)) * sd[0] + (a0[0] - bx * B + G));
            size_t d = size_t(((z - lo[2]) * oy + (y - lo[1])) * ox + (a0[0] - lo[0]));
            std::memcpy(dst + d * vs, v->data() + src * vs, size_t(a1[0] - a0[0]) * vs);
          }
      }
    }
}

}  // namespace gridleap
