#include "store/zarr_writer.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "store/zarr_codecs.h"

namespace gridleap {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

class Writer {
 public:
  Writer(BrickSource& src, const std::string& root, const ZarrWriteOptions& o) : src_(src), root_(root), o_(o) {}

  void write_all(ZarrWriteResult& r) {
    const SourceInfo& info = src_.info();
    json datasets = json::array();
    for (size_t L = 0; L < info.levels.size(); ++L) {
      write_level(int(L), r);
      const LevelDesc& d = info.levels[L];
      // The nominal voxel size of section 2 where the level is a halving of level 0, else the
      // voxel size that spans level 0's extent; z, y, x as the axes are.
      std::vector<double> scale;
      for (int a = 2; a >= 0; --a) {
        double f = double(int64_t(1) << d.halvings[a]);
        bool halving = std::abs(double(d.dims[a]) * f - double(info.dims[a])) < f;
        scale.push_back(info.spacing[a] * (halving ? f : double(info.dims[a]) / double(d.dims[a])));
      }
      datasets.push_back({{"path", std::to_string(L)},
                          {"coordinateTransformations", json::array({{{"type", "scale"}, {"scale", scale}}})}});
    }
    json axes = json::array();
    for (const char* n : {"z", "y", "x"}) axes.push_back({{"name", n}, {"type", "space"}});
    json ms = json::array({{{"version", o_.zarr_version == 2 ? "0.4" : "0.5"},
                            {"name", info.id},
                            {"axes", axes},
                            {"datasets", datasets}}});
    if (o_.zarr_version == 2) ms[0]["type"] = "mean";
    const auto& vr = info.value_range;
    json omero = {{"channels", json::array({{{"label", info.id},
                                             {"active", true},
                                             {"window", {{"min", vr[0]}, {"max", vr[1]}, {"start", vr[0]}, {"end", vr[1]}}}}})}};
    json attrs = {{"multiscales", ms}, {"omero", omero}, {"gridleap", {{"source", info.spec}, {"metadata", info.metadata}}}};
    if (o_.zarr_version == 2) {
      put(".zgroup", json{{"zarr_format", 2}}.dump(2), r);
      put(".zattrs", attrs.dump(2), r);
    } else {
      json ome = {{"version", "0.5"}, {"multiscales", ms}, {"omero", omero}};
      json group = {{"zarr_format", 3}, {"node_type", "group"},
                    {"attributes", {{"ome", ome}, {"gridleap", attrs["gridleap"]}}}};
      put("zarr.json", group.dump(2), r);
    }
  }

 private:
  void put(const std::string& key, const std::string& text, ZarrWriteResult& r) {
    put(key, reinterpret_cast<const uint8_t*>(text.data()), text.size(), r);
  }
  void put(const std::string& key, const uint8_t* data, size_t n, ZarrWriteResult& r) {
    fs::path p = fs::path(root_) / key;
    fs::create_directories(p.parent_path());
    std::ofstream f(p, std::ios::binary);
    f.write(reinterpret_cast<const char*>(data), std::streamsize(n));
    f.close();
    if (!f) throw Error(p.string() + ": write failed: " + std::strerror(errno));
    r.bytes += n;
    r.objects += 1;
  }

  zarr::CodecChain chain() const {
    zarr::CodecChain c;
    if (o_.codec != "none") c.bytes_bytes.push_back({o_.codec});
    return c;
  }

  std::string chunk_key(int L, const Dims3& pos) const {
    std::string s = std::to_string(L) + (o_.zarr_version == 2 ? "/" : "/c/");
    return s + std::to_string(pos[2]) + "/" + std::to_string(pos[1]) + "/" + std::to_string(pos[0]);
  }

  // The chunk at chunk position pos (edge C per axis), zero beyond the level, z, y, x order.
  // Returns false when every voxel is the fill value 0 (the chunk is then not stored).
  bool read_chunk(int L, const Dims3& pos, const Dims3& C, std::vector<uint8_t>& buf) {
    const Dims3& n = src_.info().levels[L].dims;
    const size_t vs = dtype_size(src_.info().dtype);
    Dims3 lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = pos[a] * C[a];
      hi[a] = std::min(lo[a] + C[a], n[a]);
    }
    const Dims3 e{hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    box_.resize(size_t(e[0] * e[1] * e[2]) * vs);
    src_.read_box(L, lo, hi, box_.data());
    buf.assign(size_t(C[0] * C[1] * C[2]) * vs, 0);
    for (int64_t z = 0; z < e[2]; ++z)
      for (int64_t y = 0; y < e[1]; ++y)
        std::memcpy(buf.data() + size_t((z * C[1] + y) * C[0]) * vs, box_.data() + size_t((z * e[1] + y) * e[0]) * vs,
                    size_t(e[0]) * vs);
    return std::any_of(box_.begin(), box_.end(), [](uint8_t b) { return b != 0; });
  }

  void write_level(int L, ZarrWriteResult& r) {
    const SourceInfo& info = src_.info();
    const Dims3& n = info.levels[L].dims;
    const DType dt = info.dtype;
    // Chunks no larger than the level, so small coarse levels are one small chunk.
    Dims3 C, S;
    for (int a = 0; a < 3; ++a) {
      C[a] = std::min(o_.chunk, n[a]);
      S[a] = o_.shard > 0 ? std::min(o_.shard, (n[a] + C[a] - 1) / C[a] * C[a]) : C[a];
      S[a] = (S[a] + C[a] - 1) / C[a] * C[a];
    }
    const std::vector<int64_t> cshape{C[2], C[1], C[0]};
    const zarr::CodecChain codecs = chain();
    const std::string L_s = std::to_string(L);
    json compressor = nullptr, v3codecs = json::array({{{"name", "bytes"}, {"configuration", {{"endian", "little"}}}}});
    if (o_.codec == "blosc") {
      compressor = {{"id", "blosc"}, {"cname", "lz4"}, {"clevel", 5}, {"shuffle", 1}, {"blocksize", 0}};
      v3codecs.push_back({{"name", "blosc"},
                          {"configuration",
                           {{"cname", "lz4"}, {"clevel", 5}, {"shuffle", "shuffle"}, {"typesize", dtype_size(dt)}, {"blocksize", 0}}}});
    } else if (o_.codec == "zstd") {
      compressor = {{"id", "zstd"}, {"level", 3}};
      v3codecs.push_back({{"name", "zstd"}, {"configuration", {{"level", 3}, {"checksum", false}}}});
    }
    const std::vector<int64_t> shape{n[2], n[1], n[0]};
    if (o_.zarr_version == 2) {
      json za = {{"zarr_format", 2}, {"shape", shape},       {"chunks", cshape}, {"dtype", std::string("<") + (dt == DType::U8 ? "u1" : dt == DType::U16 ? "u2" : dt == DType::I16 ? "i2" : "f4")},
                 {"compressor", compressor}, {"fill_value", 0}, {"order", "C"},   {"filters", nullptr},
                 {"dimension_separator", "/"}};
      if (dt == DType::U8) za["dtype"] = "|u1";
      put(L_s + "/.zarray", za.dump(2), r);
    } else {
      json codecs_json = v3codecs;
      if (o_.shard > 0)
        codecs_json = json::array({{{"name", "sharding_indexed"},
                                    {"configuration",
                                     {{"chunk_shape", cshape},
                                      {"codecs", v3codecs},
                                      {"index_codecs", json::array({{{"name", "bytes"}, {"configuration", {{"endian", "little"}}}},
                                                                    {{"name", "crc32c"}}})},
                                      {"index_location", "end"}}}}});
      json za = {{"zarr_format", 3},
                 {"node_type", "array"},
                 {"shape", shape},
                 {"data_type", dtype_name(dt)},
                 {"chunk_grid", {{"name", "regular"}, {"configuration", {{"chunk_shape", std::vector<int64_t>{S[2], S[1], S[0]}}}}}},
                 {"chunk_key_encoding", {{"name", "default"}, {"configuration", {{"separator", "/"}}}}},
                 {"fill_value", 0},
                 {"codecs", codecs_json},
                 {"dimension_names", {"z", "y", "x"}},
                 {"attributes", json::object()}};
      put(L_s + "/zarr.json", za.dump(2), r);
    }
    std::vector<uint8_t> buf;
    const Dims3 cg{(n[0] + C[0] - 1) / C[0], (n[1] + C[1] - 1) / C[1], (n[2] + C[2] - 1) / C[2]};
    const Dims3 sg{(n[0] + S[0] - 1) / S[0], (n[1] + S[1] - 1) / S[1], (n[2] + S[2] - 1) / S[2]};
    if (o_.shard <= 0) {
      for (int64_t z = 0; z < cg[2]; ++z)
        for (int64_t y = 0; y < cg[1]; ++y)
          for (int64_t x = 0; x < cg[0]; ++x) {
            ++r.chunks;
            if (!read_chunk(L, {x, y, z}, C, buf)) {
              ++r.empty_chunks;
              continue;
            }
            auto enc = zarr::encode_chunk(codecs, buf.data(), cshape, dt);
            put(chunk_key(L, {x, y, z}), enc.data(), enc.size(), r);
          }
      return;
    }
    zarr::Sharding sh;
    sh.index_codecs.bytes_bytes.push_back({"crc32c"});
    const Dims3 per{S[0] / C[0], S[1] / C[1], S[2] / C[2]};
    for (int64_t sz = 0; sz < sg[2]; ++sz)
      for (int64_t sy = 0; sy < sg[1]; ++sy)
        for (int64_t sx = 0; sx < sg[0]; ++sx) {
          std::vector<uint64_t> index(size_t(per[0] * per[1] * per[2]) * 2, ~uint64_t(0));
          std::vector<uint8_t> shard;
          // Inner chunks in C order of (z, y, x) within the shard, as the index lists them.
          for (int64_t iz = 0; iz < per[2]; ++iz)
            for (int64_t iy = 0; iy < per[1]; ++iy)
              for (int64_t ix = 0; ix < per[0]; ++ix) {
                Dims3 pos{sx * per[0] + ix, sy * per[1] + iy, sz * per[2] + iz};
                if (pos[0] >= cg[0] || pos[1] >= cg[1] || pos[2] >= cg[2]) continue;
                ++r.chunks;
                if (!read_chunk(L, pos, C, buf)) {
                  ++r.empty_chunks;
                  continue;
                }
                auto enc = zarr::encode_chunk(codecs, buf.data(), cshape, dt);
                size_t i = size_t((iz * per[1] + iy) * per[0] + ix);
                index[2 * i] = shard.size();
                index[2 * i + 1] = enc.size();
                shard.insert(shard.end(), enc.begin(), enc.end());
              }
          if (shard.empty()) continue;
          auto idx = zarr::encode_shard_index(sh, index);
          shard.insert(shard.end(), idx.begin(), idx.end());
          put(chunk_key(L, {sx, sy, sz}), shard.data(), shard.size(), r);
        }
  }

  BrickSource& src_;
  std::string root_;
  ZarrWriteOptions o_;
  std::vector<uint8_t> box_;
};

}  // namespace

ZarrWriteResult write_ome_zarr(BrickSource& src, const std::string& out, const ZarrWriteOptions& opts) {
  if (opts.zarr_version != 2 && opts.zarr_version != 3)
    throw UsageError("--zarr-version: " + std::to_string(opts.zarr_version) + " is not 2 or 3");
  if (opts.chunk < 1 || opts.chunk > 4096) throw UsageError("--chunk: " + std::to_string(opts.chunk) + " is not in 1..4096");
  if (opts.shard != 0) {
    if (opts.zarr_version != 3) throw UsageError("--shard: sharding needs --zarr-version 3");
    if (opts.shard < opts.chunk || opts.shard % opts.chunk != 0)
      throw UsageError("--shard: " + std::to_string(opts.shard) + " is not a multiple of --chunk " + std::to_string(opts.chunk));
  }
  if (opts.codec != "blosc" && opts.codec != "zstd" && opts.codec != "none")
    throw UsageError("--codec: '" + opts.codec + "' is not blosc, zstd or none");
  if (fs::exists(out)) throw UsageError(out + ": already exists (remove it first)");
  fs::path target = fs::absolute(out);
  fs::path tmp = target.parent_path() / (target.filename().string() + "." + std::to_string(::getpid()) + ".partial");
  auto t0 = std::chrono::steady_clock::now();
  ZarrWriteResult r;
  try {
    fs::remove_all(tmp);
    fs::create_directories(tmp);
    Writer(src, tmp.string(), opts).write_all(r);
    if (::rename(tmp.c_str(), target.c_str()) != 0) throw Error(out + ": cannot rename: " + std::strerror(errno));
  } catch (const fs::filesystem_error& e) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw Error(out + ": " + e.what());
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace gridleap
