#pragma once
// OME-Zarr metadata: the multiscale image (NGFF 0.4 on Zarr v2, NGFF 0.5 on Zarr v3) and each
// level's array (shape, chunking, dtype, fill value, codec chain), parsed from the objects of
// an ObjectStore. Every failure is an Error naming the metadata object and the field.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/dtype.h"
#include "store/object_store.h"

namespace gridleap::zarr {

// One codec of a chain, as Zarr v3 names them; Zarr v2's compressor and dtype map onto these.
struct Codec {
  Codec() = default;
  Codec(std::string n) : name(std::move(n)) {}  // NOLINT: implicit, so chains read {"zstd"}
  std::string name;  // "bytes", "transpose", "blosc", "zstd", "gzip", "zlib", "crc32c"
  bool big_endian = false;        // bytes
  std::vector<int> order;         // transpose: encoded axis i is decoded axis order[i]
};

// The codecs turning a chunk's array into the stored bytes: array->array, one array->bytes
// ("bytes"), then bytes->bytes, applied in that order when encoding.
struct CodecChain {
  std::vector<Codec> array_array;
  Codec array_bytes{"bytes"};
  std::vector<Codec> bytes_bytes;
};

struct Sharding {
  std::vector<int64_t> inner;  // inner chunk shape
  CodecChain codecs, index_codecs;
  bool index_at_end = true;
};

struct Array {
  std::string path;       // key prefix of the array within the store ("0", "s1", ...)
  std::string meta_key;   // ".zarray" or "zarr.json" under path, for messages
  int zarr_format = 2;
  std::vector<int64_t> shape, chunks;  // chunks: the stored object's grid (shards when sharded)
  DType dtype = DType::U8;
  double fill = 0;
  CodecChain codecs;
  std::optional<Sharding> sharding;
  char separator = '.';
  bool v2_keys = true;  // chunk keys "0.0.0" (v2 style) rather than "c/0/0/0"

  // The shape of what one decode yields: the inner chunk when sharded, else the chunk.
  const std::vector<int64_t>& read_chunk_shape() const { return sharding ? sharding->inner : chunks; }
  std::string chunk_key(const std::vector<int64_t>& idx) const;
};

struct Axis {
  std::string name, type;
};

struct Multiscale {
  int zarr_format = 2;
  std::string version;             // NGFF version, e.g. "0.4", "0.5"
  std::string meta_key;            // ".zattrs" or "zarr.json"
  std::vector<Axis> axes;          // array axis order
  std::vector<Array> levels;       // finest first
  std::vector<std::vector<double>> scales;  // per level, per array axis (dataset x global)
  nlohmann::json attributes;       // the group's attributes (omero, multiscales, ...)
  // Index of the array axis named x, y, z, c, t; -1 where absent.
  int axis(char name) const;
};

// True when the store's root is a Zarr group (zarr.json, .zattrs or .zgroup). Throws Error when
// the store cannot tell (403, a server down after retries): that, not "no image", is the problem.
bool looks_like_ome_zarr(ObjectStore& store);

// Reads the group metadata and every level's array metadata. `where` names the source.
Multiscale read_multiscale(ObjectStore& store);

// A level's array metadata alone (for tests and for export's read-back check).
Array read_array(ObjectStore& store, const std::string& path);

}  // namespace gridleap::zarr
