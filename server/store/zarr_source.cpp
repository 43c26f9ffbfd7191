#include "store/zarr_source.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>

#include "core/error.h"
#include "store/chunk_cache.h"
#include "store/downsample.h"
#include "store/zarr_codecs.h"

namespace gridleap {

namespace {

uint64_t now_ns() {
  return uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::steady_clock::now().time_since_epoch())
                      .count());
}

std::string dims_str(const Dims3& d) {
  return std::to_string(d[0]) + "," + std::to_string(d[1]) + "," + std::to_string(d[2]);
}

// "PATH?c=1&t=0" -> PATH and its selection.
struct Spec {
  std::string location;
  int64_t c = 0, t = 0;
};

Spec parse_spec(const std::string& spec) {
  Spec s;
  size_t q = spec.rfind('?');
  s.location = spec.substr(0, q);
  if (q == std::string::npos) return s;
  std::string rest = spec.substr(q + 1);
  size_t pos = 0;
  while (pos <= rest.size()) {
    size_t amp = rest.find('&', pos);
    std::string kv = rest.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
    size_t eq = kv.find('=');
    std::string k = kv.substr(0, eq), v = eq == std::string::npos ? "" : kv.substr(eq + 1);
    if (k != "c" && k != "t") throw UsageError(spec + ": unknown selection '" + kv + "' (use ?c=N&t=N)");
    try {
      size_t used = 0;
      long long n = std::stoll(v, &used);
      if (used != v.size() || n < 0) throw std::invalid_argument("");
      (k == "c" ? s.c : s.t) = n;
    } catch (const std::exception&) {
      throw UsageError(spec + ": selection '" + kv + "' needs a non-negative integer");
    }
    if (amp == std::string::npos) break;
    pos = amp + 1;
  }
  return s;
}

template <class T>
void fill_as(std::vector<uint8_t>& v, double value) {
  T x = T(value);
  auto* p = reinterpret_cast<T*>(v.data());
  std::fill(p, p + v.size() / sizeof(T), x);
}

void fill_value(std::vector<uint8_t>& v, DType t, double value) {
  switch (t) {
    case DType::U8: return fill_as<uint8_t>(v, value);
    case DType::U16: return fill_as<uint16_t>(v, value);
    case DType::I16: return fill_as<int16_t>(v, value);
    case DType::F32: return fill_as<float>(v, value);
  }
}

// Where each output voxel along one axis comes from: which chunk and which voxel in it.
struct AxisMap {
  std::vector<int64_t> chunk, local;
  int64_t first = 0, last = 0;                 // chunk range touched
  std::vector<std::vector<int64_t>> members;   // output indices per chunk first..last
};

AxisMap map_axis(int64_t lo, int64_t len, int64_t n, int64_t C) {
  AxisMap m;
  m.chunk.resize(size_t(len));
  m.local.resize(size_t(len));
  m.first = std::numeric_limits<int64_t>::max();
  m.last = -1;
  for (int64_t i = 0; i < len; ++i) {
    int64_t c = std::clamp(lo + i, int64_t(0), n - 1);
    m.chunk[i] = c / C;
    m.local[i] = c % C;
    m.first = std::min(m.first, m.chunk[i]);
    m.last = std::max(m.last, m.chunk[i]);
  }
  m.members.resize(size_t(m.last - m.first + 1));
  for (int64_t i = 0; i < len; ++i) m.members[size_t(m.chunk[i] - m.first)].push_back(i);
  return m;
}

}  // namespace

std::string ZarrSource::location_of(const std::string& spec) { return parse_spec(spec).location; }

ZarrSource::ZarrSource(const std::string& spec, uint64_t cache_bytes)
    : ZarrSource(spec, cache_bytes, open_object_store(parse_spec(spec).location), {}) {}

ZarrSource::ZarrSource(const std::string& spec, uint64_t cache_bytes, std::unique_ptr<ObjectStore> store, Reads read)
    : spec_(spec), cache_(cache_bytes) {
  Spec s = parse_spec(spec);
  c_ = s.c;
  t_ = s.t;
  store_ = std::move(store);
  if (is_remote_url(s.location)) fetchers_ = std::make_unique<ThreadPool>(8);
  ms_ = read_metadata(*store_, std::move(read));
  // Chunks fetched from afar may be kept on local disk, keyed by the image's metadata; the
  // metadata itself was read fresh above.
  const std::string fingerprint = metadata_id();
  store_ = with_chunk_cache(std::move(store_), DiskChunkCache::from_env(), fingerprint);
  const int ax = ms_.axis('x'), ay = ms_.axis('y'), az = ms_.axis('z'), ac = ms_.axis('c'), at = ms_.axis('t');
  const auto& l0 = ms_.levels[0];
  int64_t nc = ac >= 0 ? l0.shape[ac] : 1, nt = at >= 0 ? l0.shape[at] : 1;
  if (c_ >= nc) throw UsageError(spec + ": channel " + std::to_string(c_) + " out of range (the image has " + std::to_string(nc) + ")");
  if (t_ >= nt) throw UsageError(spec + ": time step " + std::to_string(t_) + " out of range (the image has " + std::to_string(nt) + ")");

  auto xyz = [&](const std::vector<int64_t>& v, int64_t absent) {
    return Dims3{v[ax], v[ay], az >= 0 ? v[az] : absent};
  };
  info_.spec = spec;
  std::filesystem::path p(s.location);
  std::string stem = p.filename().string().empty() ? p.parent_path().filename().string() : p.filename().string();
  for (const char* ext : {".ome.zarr", ".zarr"})
    if (stem.size() > std::strlen(ext) && stem.compare(stem.size() - std::strlen(ext), std::string::npos, ext) == 0) {
      stem.resize(stem.size() - std::strlen(ext));
      break;
    }
  info_.id = stem;
  info_.dtype = l0.dtype;
  info_.dims = xyz(l0.shape, 1);
  for (int a = 0; a < 3; ++a) info_.spacing[a] = a == 2 && az < 0 ? 1.0 : ms_.scales[0][a == 0 ? ax : a == 1 ? ay : az];
  size_t key_base = 0;
  ranges_.resize(ms_.levels.size());
  for (size_t L = 0; L < ms_.levels.size(); ++L) {
    const auto& a = ms_.levels[L];
    Level lv;
    lv.chunk = xyz(a.read_chunk_shape(), 1);
    LevelDesc d;
    d.dims = xyz(a.shape, 1);
    lv.grid = brick_grid(d.dims, 1);
    for (int k = 0; k < 3; ++k) lv.grid[k] = (d.dims[k] + lv.chunk[k] - 1) / lv.chunk[k];
    lv.key_base = key_base;
    key_base += size_t(lv.grid[0] * lv.grid[1] * lv.grid[2]);
    ranges_[L].resize(size_t(lv.grid[0] * lv.grid[1] * lv.grid[2]));
    if (L > 0) {
      const LevelDesc& prev = info_.levels.back();
      for (int k = 0; k < 3; ++k) {
        d.halved[k] = d.dims[k] < prev.dims[k];
        d.halvings[k] = int(std::lround(std::log2(double(info_.dims[k]) / double(d.dims[k]))));
      }
    }
    info_.levels.push_back(d);
    lv_.push_back(std::move(lv));
  }
  info_.disk_brick = std::max({lv_[0].chunk[0], lv_[0].chunk[1], lv_[0].chunk[2]});
  info_.ghost = 0;
  std::string comp;
  for (auto& c : (l0.sharding ? l0.sharding->codecs : l0.codecs).bytes_bytes)
    if (c.name != "crc32c") comp += (comp.empty() ? "" : "+") + c.name;
  info_.compression = comp.empty() ? "none" : comp;

  nlohmann::json levels = nlohmann::json::array();
  for (size_t L = 0; L < ms_.levels.size(); ++L) {
    const auto& a = ms_.levels[L];
    nlohmann::json lj{{"path", a.path}, {"shape", a.shape}, {"chunks", a.read_chunk_shape()}, {"scale", ms_.scales[L]}};
    if (a.sharding) lj["shard"] = a.chunks;
    levels.push_back(lj);
  }
  nlohmann::json axes = nlohmann::json::array();
  for (auto& a : ms_.axes) axes.push_back(a.name);
  info_.metadata["ome_zarr"] = {{"ngff_version", ms_.version}, {"zarr_format", ms_.zarr_format}, {"axes", axes},
                                {"channels", nc}, {"channel", c_}, {"time_steps", nt}, {"time_step", t_},
                                {"datasets", levels}};
  load_ranges();
  build_levels();

  // value_range: the channel's omero window where the image states it, else the coarsest
  // source level's (it is read whole anyway when levels are built from it).
  bool have = false;
  const auto& at_json = ms_.attributes.contains("ome") ? ms_.attributes["ome"] : ms_.attributes;
  if (at_json.contains("omero") && at_json["omero"].is_object() && at_json["omero"].contains("channels")) {
    const auto& ch = at_json["omero"]["channels"];
    if (ch.is_array() && size_t(c_) < ch.size() && ch[c_].contains("window")) {
      const auto& w = ch[c_]["window"];
      if (w.contains("min") && w.contains("max") && w["min"].is_number() && w["max"].is_number()) {
        info_.value_range = {w["min"].get<double>(), w["max"].get<double>()};
        have = true;
      }
    }
  }
  if (!have) {
    int L = source_levels() - 1;
    const Dims3& n = info_.levels[L].dims;
    std::vector<uint8_t> buf(size_t(n[0] * n[1] * n[2]) * dtype_size(info_.dtype));
    read_box(L, {0, 0, 0}, n, buf.data());
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (size_t i = 0; i < buf.size() / dtype_size(info_.dtype); ++i) {
      double v = load_voxel(buf.data(), info_.dtype, i);
      if (std::isnan(v)) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    if (!(lo <= hi)) lo = hi = 0;
    info_.value_range = {lo, hi};
    info_.metadata["ome_zarr"]["value_range_from_level"] = L;
  }
}

ZarrSource::~ZarrSource() {
  try {
    save_ranges();
  } catch (...) {
    // A cache that cannot be written only costs the next run its head start.
  }
}

void ZarrSource::build_levels() {
  const int top = source_levels() - 1;
  const LevelDesc& c = info_.levels[top];
  std::array<double, 3> vox;
  for (int a = 0; a < 3; ++a) vox[a] = info_.spacing[a] * double(info_.dims[a]) / double(c.dims[a]);
  auto more = compute_levels(c.dims, vox, kZarrBuiltLevelBrick);
  const size_t vs = dtype_size(info_.dtype);
  for (size_t k = 1; k < more.size(); ++k) {
    LevelDesc d = more[k];
    const LevelDesc& prev = info_.levels.back();
    for (int a = 0; a < 3; ++a) d.halvings[a] = prev.halvings[a] + (d.halved[a] ? 1 : 0);
    const int L = int(info_.levels.size()) - 1;  // the level it is built from
    const Dims3& n = prev.dims;
    Level lv;
    lv.built.resize(size_t(d.dims[0] * d.dims[1] * d.dims[2]) * vs);
    const size_t in_slice = size_t(n[0] * n[1]) * vs, out_slice = size_t(d.dims[0] * d.dims[1]) * vs;
    std::vector<uint8_t> a(in_slice), b(in_slice);
    for (int64_t z = 0; z < d.dims[2]; ++z) {
      int64_t z0 = d.halved[2] ? 2 * z : z;
      bool two = d.halved[2] && z0 + 1 < n[2];
      read_box(L, {0, 0, z0}, {n[0], n[1], z0 + 1}, a.data());
      if (two) read_box(L, {0, 0, z0 + 1}, {n[0], n[1], z0 + 2}, b.data());
      downsample_slice(info_.dtype, a.data(), two ? b.data() : nullptr, n[0], n[1], d.halved[0], d.halved[1],
                       lv.built.data() + size_t(z) * out_slice);
    }
    info_.levels.push_back(d);
    lv_.push_back(std::move(lv));
    ranges_.emplace_back();
  }
}

std::shared_ptr<const std::vector<uint64_t>> ZarrSource::shard_index(const zarr::Array& a, const std::string& key) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    auto it = shards_.find(key);
    if (it != shards_.end()) return it->second;
  }
  const auto& sh = *a.sharding;
  size_t n = 1;
  for (size_t i = 0; i < a.chunks.size(); ++i) n *= size_t(a.chunks[i] / sh.inner[i]);
  const size_t ib = zarr::shard_index_bytes(sh, n);
  std::shared_ptr<const std::vector<uint64_t>> idx;
  std::optional<uint64_t> size;
  ObjectStore::Tail tail;
  try {
    // An index at the end comes with the shard's size in one request.
    if (sh.index_at_end) {
      tail = store_->get_tail(key, ib);
      size = tail.size;
    } else {
      size = store_->size(key);
    }
  } catch (const Error&) {
    // Missing, or failing: get() tells which (a missing shard is all fill value).
    if (store_->get(key)) throw;
  }
  if (size) {
    if (*size < ib)
      throw Error(store_->url(key) + ": truncated shard (" + std::to_string(*size) + " bytes, its index alone has " +
                  std::to_string(ib) + ")");
    auto raw = sh.index_at_end ? std::move(tail.bytes) : store_->get_range(key, 0, ib);
    auto pairs = zarr::decode_shard_index(sh, std::move(raw), n, store_->url(key));
    for (size_t i = 0; i < n; ++i) {
      uint64_t off = pairs[2 * i], len = pairs[2 * i + 1];
      if (off == ~uint64_t(0) && len == ~uint64_t(0)) continue;
      if (off > *size || len > *size - off)
        throw Error(store_->url(key) + ": corrupt shard index (inner chunk " + std::to_string(i) + " lies outside the shard)");
    }
    idx = std::make_shared<const std::vector<uint64_t>>(std::move(pairs));
  }
  std::lock_guard<std::mutex> lk(mu_);
  shards_[key] = idx;
  return idx;
}

std::vector<int64_t> ZarrSource::shard_of(const zarr::Array& a, const std::vector<int64_t>& idx, size_t* inner) const {
  const auto& sh = *a.sharding;
  std::vector<int64_t> shard(idx.size());
  *inner = 0;
  for (size_t i = 0; i < idx.size(); ++i) {
    int64_t per = a.chunks[i] / sh.inner[i];
    shard[i] = idx[i] / per;
    *inner = *inner * size_t(per) + size_t(idx[i] % per);
  }
  return shard;
}

std::optional<std::vector<uint8_t>> ZarrSource::fetch(const zarr::Array& a, const std::vector<int64_t>& idx) {
  if (!a.sharding) return store_->get(a.chunk_key(idx));
  size_t inner = 0;
  std::string key = a.chunk_key(shard_of(a, idx, &inner));
  auto index = shard_index(a, key);
  if (!index) return std::nullopt;
  uint64_t off = (*index)[2 * inner], len = (*index)[2 * inner + 1];
  if (off == ~uint64_t(0) && len == ~uint64_t(0)) return std::nullopt;
  return store_->get_range(key, off, len);
}

std::vector<int64_t> ZarrSource::chunk_index(int level, const Dims3& pos) const {
  const auto& a = ms_.levels[level];
  const int ax = ms_.axis('x'), ay = ms_.axis('y'), az = ms_.axis('z'), ac = ms_.axis('c'), at = ms_.axis('t');
  const auto& cs = a.read_chunk_shape();
  std::vector<int64_t> idx(a.shape.size(), 0);
  idx[ax] = pos[0];
  idx[ay] = pos[1];
  if (az >= 0) idx[az] = pos[2];
  if (ac >= 0) idx[ac] = c_ / cs[ac];
  if (at >= 0) idx[at] = t_ / cs[at];
  return idx;
}

std::vector<uint8_t> ZarrSource::decode(int level, const Dims3& pos) {
  uint64_t t0 = now_ns();
  auto stored = fetch(ms_.levels[level], chunk_index(level, pos));
  io_ns_ += now_ns() - t0;
  return decode_stored(level, pos, std::move(stored));
}

std::vector<uint8_t> ZarrSource::decode_stored(int level, const Dims3& pos, std::optional<std::vector<uint8_t>> stored) {
  const auto& a = ms_.levels[level];
  const Level& lv = lv_[level];
  const int ax = ms_.axis('x'), ay = ms_.axis('y'), az = ms_.axis('z'), ac = ms_.axis('c'), at = ms_.axis('t');
  const auto& cs = a.read_chunk_shape();
  std::vector<int64_t> idx = chunk_index(level, pos);
  std::string where = store_->url(a.chunk_key(idx));
  if (a.sharding) where += " (inner chunk " + dims_str(pos) + " of level " + std::to_string(level) + ")";
  const size_t vs = dtype_size(a.dtype);
  const size_t n = size_t(lv.chunk[0] * lv.chunk[1] * lv.chunk[2]);
  std::vector<uint8_t> out(n * vs);
  uint64_t t1 = now_ns();
  if (!stored) {
    fill_value(out, a.dtype, a.fill);
  } else {
    const auto& chain = a.sharding ? a.sharding->codecs : a.codecs;
    std::vector<uint8_t> arr = zarr::decode_chunk(chain, std::move(*stored), cs, a.dtype, where);
    // The chunk's slab at the selected channel and time step, as z, y, x with x fastest.
    std::vector<size_t> st(cs.size(), 1);
    for (int i = int(cs.size()) - 2; i >= 0; --i) st[i] = st[i + 1] * size_t(cs[i + 1]);
    size_t base = 0;
    if (ac >= 0) base += size_t(c_ % cs[ac]) * st[ac];
    if (at >= 0) base += size_t(t_ % cs[at]) * st[at];
    const size_t sx = st[ax], sy = st[ay], sz = az >= 0 ? st[az] : 0;
    uint8_t* d = out.data();
    for (int64_t z = 0; z < lv.chunk[2]; ++z)
      for (int64_t y = 0; y < lv.chunk[1]; ++y) {
        size_t row = base + size_t(z) * sz + size_t(y) * sy;
        if (sx == 1) {
          std::memcpy(d, arr.data() + row * vs, size_t(lv.chunk[0]) * vs);
          d += size_t(lv.chunk[0]) * vs;
        } else {
          for (int64_t x = 0; x < lv.chunk[0]; ++x, d += vs) std::memcpy(d, arr.data() + (row + size_t(x) * sx) * vs, vs);
        }
      }
  }
  dec_ns_ += now_ns() - t1;
  // Learn the chunk's range over the voxels inside the level (edge chunks are padded).
  const Dims3& dims = info_.levels[level].dims;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int64_t z = 0; z < std::min(lv.chunk[2], dims[2] - pos[2] * lv.chunk[2]); ++z)
    for (int64_t y = 0; y < std::min(lv.chunk[1], dims[1] - pos[1] * lv.chunk[1]); ++y) {
      size_t row = size_t((z * lv.chunk[1] + y) * lv.chunk[0]);
      for (int64_t x = 0; x < std::min(lv.chunk[0], dims[0] - pos[0] * lv.chunk[0]); ++x) {
        double v = load_voxel(out.data(), a.dtype, row + size_t(x));
        if (std::isnan(v)) continue;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  if (!(lo <= hi)) lo = hi = std::numeric_limits<double>::quiet_NaN();
  {
    std::lock_guard<std::mutex> lk(mu_);
    // Rounded outwards so that the float range stays conservative for every dtype.
    auto& r = ranges_[level][size_t((pos[2] * lv.grid[1] + pos[1]) * lv.grid[0] + pos[0])];
    r.lo = float(lo);
    r.hi = float(hi);
    if (double(r.lo) > lo) r.lo = std::nextafter(r.lo, -std::numeric_limits<float>::infinity());
    if (double(r.hi) < hi) r.hi = std::nextafter(r.hi, std::numeric_limits<float>::infinity());
    r.known = true;
    ranges_dirty_ = true;
  }
  return out;
}

size_t ZarrSource::cache_key(int level, const Dims3& pos) const {
  const Level& lv = lv_[level];
  return lv.key_base + size_t((pos[2] * lv.grid[1] + pos[1]) * lv.grid[0] + pos[0]);
}

HostCache::Value ZarrSource::chunk(int level, const Dims3& pos) {
  return cache_.get(cache_key(level, pos), [&] { return std::make_shared<const std::vector<uint8_t>>(decode(level, pos)); });
}

void ZarrSource::check_level(int level) const {
  if (level < 0 || size_t(level) >= info_.levels.size())
    throw UsageError(spec_ + ": level " + std::to_string(level) + " out of range (the source has " +
                     std::to_string(info_.levels.size()) + " levels)");
}

void ZarrSource::gather(int level, const Dims3& lo, const Dims3& len, void* out) {
  const Dims3& n = info_.levels[level].dims;
  const size_t vs = dtype_size(info_.dtype);
  auto* dst = static_cast<uint8_t*>(out);
  const Level& lv = lv_[level];
  if (level >= source_levels()) {
    for (int64_t k = 0; k < len[2]; ++k) {
      int64_t z = std::clamp(lo[2] + k, int64_t(0), n[2] - 1);
      for (int64_t j = 0; j < len[1]; ++j) {
        int64_t y = std::clamp(lo[1] + j, int64_t(0), n[1] - 1);
        const uint8_t* src = lv.built.data() + size_t((z * n[1] + y) * n[0]) * vs;
        uint8_t* row = dst + size_t((k * len[1] + j) * len[0]) * vs;
        for (int64_t i = 0; i < len[0]; ++i)
          std::memcpy(row + size_t(i) * vs, src + size_t(std::clamp(lo[0] + i, int64_t(0), n[0] - 1)) * vs, vs);
      }
    }
    return;
  }
  AxisMap m[3];
  for (int a = 0; a < 3; ++a) m[a] = map_axis(lo[a], len[a], n[a], lv.chunk[a]);
  // One chunk at a time, so a large box holds little beyond the cache.
  for (int64_t cz = m[2].first; cz <= m[2].last; ++cz)
    for (int64_t cy = m[1].first; cy <= m[1].last; ++cy)
      for (int64_t cx = m[0].first; cx <= m[0].last; ++cx) {
        auto v = chunk(level, {cx, cy, cz});
        const uint8_t* src = v->data();
        const auto& xs = m[0].members[size_t(cx - m[0].first)];
        for (int64_t k : m[2].members[size_t(cz - m[2].first)])
          for (int64_t j : m[1].members[size_t(cy - m[1].first)]) {
            uint8_t* row = dst + size_t((k * len[1] + j) * len[0]) * vs;
            size_t srow = size_t((m[2].local[k] * lv.chunk[1] + m[1].local[j]) * lv.chunk[0]);
            size_t q = 0;
            while (q < xs.size()) {
              // A run of consecutive outputs from consecutive chunk voxels becomes one memcpy.
              size_t e = q + 1;
              while (e < xs.size() && xs[e] == xs[e - 1] + 1 && m[0].local[xs[e]] == m[0].local[xs[e - 1]] + 1) ++e;
              std::memcpy(row + size_t(xs[q]) * vs, src + (srow + size_t(m[0].local[xs[q]])) * vs, (e - q) * vs);
              q = e;
            }
          }
      }
}

void ZarrSource::read_brick(int level, const Dims3& brick, int b, int g, void* out) {
  check_level(level);
  if (b < 1 || b > 1024) throw UsageError(spec_ + ": render brick " + std::to_string(b) + " not in 1..1024");
  if (g < 0 || g > 16) throw UsageError(spec_ + ": ghost " + std::to_string(g) + " out of range");
  Dims3 gr = brick_grid(info_.levels[level].dims, b);
  for (int a = 0; a < 3; ++a)
    if (brick[a] < 0 || brick[a] >= gr[a])
      throw UsageError(spec_ + ": render brick " + dims_str(brick) + " outside level " + std::to_string(level) +
                       " grid " + dims_str(gr));
  int64_t e = b + 2 * g;
  gather(level, {brick[0] * b - g, brick[1] * b - g, brick[2] * b - g}, {e, e, e}, out);
}

std::optional<std::array<double, 2>> ZarrSource::brick_range(int level, const Dims3& brick, int b, int g) {
  check_level(level);
  const Dims3& n = info_.levels[level].dims;
  Dims3 lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::clamp<int64_t>(brick[a] * b - g, 0, n[a] - 1);
    hi[a] = std::clamp<int64_t>(brick[a] * b + b + g, lo[a] + 1, n[a]);
  }
  std::array<double, 2> r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  if (level >= source_levels()) {
    // Built levels are in memory: their range is read directly.
    const auto& buf = lv_[level].built;
    for (int64_t z = lo[2]; z < hi[2]; ++z)
      for (int64_t y = lo[1]; y < hi[1]; ++y)
        for (int64_t x = lo[0]; x < hi[0]; ++x) {
          double v = load_voxel(buf.data(), info_.dtype, size_t((z * n[1] + y) * n[0] + x));
          if (std::isnan(v)) continue;
          r[0] = std::min(r[0], v);
          r[1] = std::max(r[1], v);
        }
    if (!(r[0] <= r[1])) return std::nullopt;
    return r;
  }
  const Level& lv = lv_[level];
  std::lock_guard<std::mutex> lk(mu_);
  bool any = false;
  for (int64_t z = lo[2] / lv.chunk[2]; z <= (hi[2] - 1) / lv.chunk[2]; ++z)
    for (int64_t y = lo[1] / lv.chunk[1]; y <= (hi[1] - 1) / lv.chunk[1]; ++y)
      for (int64_t x = lo[0] / lv.chunk[0]; x <= (hi[0] - 1) / lv.chunk[0]; ++x) {
        const Range& cr = ranges_[level][size_t((z * lv.grid[1] + y) * lv.grid[0] + x)];
        if (!cr.known) return std::nullopt;
        if (std::isnan(cr.lo)) continue;  // all NaN: contributes nothing
        r[0] = std::min(r[0], double(cr.lo));
        r[1] = std::max(r[1], double(cr.hi));
        any = true;
      }
  if (!any) return std::nullopt;
  return r;
}

void ZarrSource::read_box(int level, const Dims3& lo, const Dims3& hi, void* out) {
  check_level(level);
  const Dims3& n = info_.levels[level].dims;
  for (int a = 0; a < 3; ++a)
    if (lo[a] < 0 || hi[a] > n[a] || lo[a] >= hi[a])
      throw UsageError(spec_ + ": box " + dims_str(lo) + "," + dims_str(hi) + " is empty or outside level " +
                       std::to_string(level) + " dims " + dims_str(n));
  gather(level, lo, {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}, out);
}

CacheStats ZarrSource::cache_stats() const {
  CacheStats s = cache_.stats();
  s.io_ms = double(io_ns_.load()) / 1e6;
  s.decompress_ms = double(dec_ns_.load()) / 1e6;
  TransportStats t = store_->stats();
  s.fetch_requests = t.requests;
  s.fetch_bytes = t.bytes;
  s.fetch_retries = t.retries;
  s.fetch_ms = t.latency_ms;

  return s;
}

}  // namespace gridleap
