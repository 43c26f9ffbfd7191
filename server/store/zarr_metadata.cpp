#include "store/zarr_metadata.h"

#include <cmath>
#include <cstring>
#include <future>
#include <limits>

#include "core/error.h"

namespace gridleap::zarr {

using nlohmann::json;

namespace {

// Errors about one metadata object: "URL: field 'F': problem".
struct Where {
  ObjectStore& store;
  std::string key;
  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw Error(store.url(key) + ": field '" + field + "': " + problem);
  }
};

std::optional<json> get_json(ObjectStore& store, const std::string& key) {
  auto bytes = store.get(key);
  if (!bytes) return std::nullopt;
  try {
    return json::parse(bytes->begin(), bytes->end());
  } catch (const json::exception& e) {
    throw Error(store.url(key) + ": not valid JSON (" + e.what() + ")");
  }
}

std::string join(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  return a.back() == '/' ? a + b : a + "/" + b;
}

const json& need(const Where& w, const json& obj, const std::string& field) {
  if (!obj.is_object() || !obj.contains(field)) w.fail(field, "missing");
  return obj.at(field);
}

std::vector<int64_t> int_list(const Where& w, const json& v, const std::string& field) {
  if (!v.is_array() || v.empty()) w.fail(field, "expected a non-empty list of integers");
  std::vector<int64_t> out;
  for (auto& e : v) {
    if (!e.is_number_integer() || e.get<int64_t>() < 0) w.fail(field, "expected non-negative integers, got " + v.dump());
    out.push_back(e.get<int64_t>());
  }
  return out;
}

DType dtype_from_name(const Where& w, const std::string& field, const std::string& name) {
  if (name == "uint8") return DType::U8;
  if (name == "uint16") return DType::U16;
  if (name == "int16") return DType::I16;
  if (name == "float32") return DType::F32;
  w.fail(field, "data type '" + name + "' is not supported (uint8, uint16, int16, float32)");
}

double parse_fill(const Where& w, const json& v, DType t) {
  if (v.is_null()) return 0;
  if (v.is_number()) return v.get<double>();
  if (v.is_boolean()) return v.get<bool>() ? 1 : 0;
  if (v.is_string()) {
    std::string s = v.get<std::string>();
    if (t == DType::F32) {
      if (s == "NaN") return std::numeric_limits<double>::quiet_NaN();
      if (s == "Infinity") return std::numeric_limits<double>::infinity();
      if (s == "-Infinity") return -std::numeric_limits<double>::infinity();
      if (s.rfind("0x", 0) == 0 && s.size() == 10) {
        uint32_t bits = uint32_t(std::stoul(s.substr(2), nullptr, 16));
        float f;
        std::memcpy(&f, &bits, 4);
        return f;
      }
    }
  }
  w.fail("fill_value", "cannot use " + v.dump() + " for " + dtype_name(t));
}

Codec parse_v3_codec(const Where& w, const json& c, size_t ndim, std::optional<Sharding>* sharding,
                     const std::string& field);

CodecChain parse_v3_chain(const Where& w, const json& list, size_t ndim, std::optional<Sharding>* sharding,
                          const std::string& field) {
  if (!list.is_array() || list.empty()) w.fail(field, "expected a non-empty list of codecs");
  CodecChain chain;
  int stage = 0;  // 0: array->array, 1: after array->bytes
  for (size_t i = 0; i < list.size(); ++i) {
    std::string f = field + "[" + std::to_string(i) + "]";
    Codec c = parse_v3_codec(w, list[i], ndim, stage == 0 ? sharding : nullptr, f);
    if (c.name == "transpose") {
      if (stage != 0) w.fail(f, "transpose after the array->bytes codec");
      chain.array_array.push_back(c);
    } else if (c.name == "bytes" || c.name == "sharding_indexed") {
      if (stage != 0) w.fail(f, "a second array->bytes codec");
      if (c.name == "sharding_indexed" && (!chain.array_array.empty() || i + 1 != list.size()))
        w.fail(f, "sharding_indexed must be the only codec of the array (codecs around it are not supported)");
      chain.array_bytes = c;
      stage = 1;
    } else {
      if (stage != 1) w.fail(f, "bytes->bytes codec '" + c.name + "' before the array->bytes codec");
      chain.bytes_bytes.push_back(c);
    }
  }
  if (stage != 1) w.fail(field, "no array->bytes codec ('bytes' or 'sharding_indexed')");
  return chain;
}

Codec parse_v3_codec(const Where& w, const json& c, size_t ndim, std::optional<Sharding>* sharding,
                     const std::string& field) {
  if (!c.is_object() || !c.contains("name") || !c["name"].is_string()) w.fail(field, "expected {\"name\": ...}");
  Codec out;
  out.name = c["name"].get<std::string>();
  json cfg = c.value("configuration", json::object());
  if (out.name == "bytes") {
    std::string e = cfg.value("endian", "little");
    if (e != "little" && e != "big") w.fail(field + ".configuration.endian", "'" + e + "' is not little or big");
    out.big_endian = e == "big";
  } else if (out.name == "transpose") {
    const json& o = need(w, cfg, "order");
    if (o.is_string()) {
      for (size_t i = 0; i < ndim; ++i) out.order.push_back(o == "F" ? int(ndim - 1 - i) : int(i));
    } else {
      for (auto v : int_list(w, o, field + ".configuration.order")) out.order.push_back(int(v));
    }
    std::vector<bool> seen(ndim, false);
    if (out.order.size() != ndim) w.fail(field + ".configuration.order", "not a permutation of the array's axes");
    for (int v : out.order) {
      if (v < 0 || size_t(v) >= ndim || seen[v]) w.fail(field + ".configuration.order", "not a permutation of the array's axes");
      seen[v] = true;
    }
  } else if (out.name == "sharding_indexed") {
    if (!sharding) w.fail(field, "sharding_indexed is only supported as the array's outermost codec");
    Sharding s;
    s.inner = int_list(w, need(w, cfg, "chunk_shape"), field + ".configuration.chunk_shape");
    if (s.inner.size() != ndim) w.fail(field + ".configuration.chunk_shape", "has the wrong number of axes");
    s.codecs = parse_v3_chain(w, cfg.value("codecs", json::array({{{"name", "bytes"}}})), ndim, nullptr,
                              field + ".configuration.codecs");
    s.index_codecs = parse_v3_chain(w, cfg.value("index_codecs", json::array({{{"name", "bytes"}}, {{"name", "crc32c"}}})),
                                    ndim + 1, nullptr, field + ".configuration.index_codecs");
    if (!s.index_codecs.array_array.empty())
      w.fail(field + ".configuration.index_codecs", "transposed shard indexes are not supported");
    for (auto& b : s.index_codecs.bytes_bytes)
      if (b.name != "crc32c")
        w.fail(field + ".configuration.index_codecs", "codec '" + b.name + "' is not fixed-size (only crc32c is allowed)");
    std::string loc = cfg.value("index_location", "end");
    if (loc != "end" && loc != "start") w.fail(field + ".configuration.index_location", "'" + loc + "' is not start or end");
    s.index_at_end = loc == "end";
    *sharding = std::move(s);
  } else if (out.name == "blosc" || out.name == "zstd" || out.name == "gzip" || out.name == "crc32c") {
    // Their configurations only matter when encoding: blosc's header says how it was shuffled.
  } else {
    w.fail(field, "unknown codec '" + out.name + "'");
  }
  return out;
}

Array named_array(const std::string& path, const std::string& key, int format) {
  Array a;
  a.path = path;
  a.meta_key = key;
  a.zarr_format = format;
  return a;
}

Array parse_v2(ObjectStore& store, const std::string& path, const std::string& key, const json& j) {
  Where w{store, key};
  Array a = named_array(path, key, 2);
  a.shape = int_list(w, need(w, j, "shape"), "shape");
  a.chunks = int_list(w, need(w, j, "chunks"), "chunks");
  if (a.chunks.size() != a.shape.size()) w.fail("chunks", "has " + std::to_string(a.chunks.size()) + " axes, shape has " + std::to_string(a.shape.size()));
  const json& dt = need(w, j, "dtype");
  if (!dt.is_string()) w.fail("dtype", "structured dtype " + dt.dump() + " is not supported");
  std::string d = dt.get<std::string>();
  static const std::pair<const char*, DType> kTypes[] = {{"u1", DType::U8}, {"u2", DType::U16}, {"i2", DType::I16}, {"f4", DType::F32}};
  bool found = false;
  if (d.size() == 3 && (d[0] == '<' || d[0] == '>' || d[0] == '|'))
    for (auto& [n, t] : kTypes)
      if (d.substr(1) == n) {
        a.dtype = t;
        found = true;
      }
  if (!found) w.fail("dtype", "data type '" + d + "' is not supported (|u1, <u2, >u2, <i2, >i2, <f4, >f4)");
  a.codecs.array_bytes.big_endian = d[0] == '>';
  if (j.value("order", "C") != "C") w.fail("order", "'" + j.value("order", "") + "' is not supported (only C order)");
  if (j.contains("filters") && !j["filters"].is_null() && !j["filters"].empty()) {
    std::string id = j["filters"][0].is_object() ? j["filters"][0].value("id", "?") : j["filters"][0].dump();
    w.fail("filters", "filter '" + id + "' is not supported");
  }
  if (j.contains("compressor") && !j["compressor"].is_null()) {
    const json& c = j["compressor"];
    std::string id = c.is_object() ? c.value("id", "") : "";
    if (id != "blosc" && id != "zstd" && id != "gzip" && id != "zlib")
      w.fail("compressor", "unknown compressor '" + (id.empty() ? c.dump() : id) + "'");
    a.codecs.bytes_bytes.push_back({id});
  }
  a.fill = parse_fill(w, j.contains("fill_value") ? j["fill_value"] : json(), a.dtype);
  std::string sep = j.value("dimension_separator", ".");
  if (sep != "." && sep != "/") w.fail("dimension_separator", "'" + sep + "' is not '.' or '/'");
  a.separator = sep[0];
  a.v2_keys = true;
  return a;
}

Array parse_v3(ObjectStore& store, const std::string& path, const std::string& key, const json& j) {
  Where w{store, key};
  Array a = named_array(path, key, 3);
  if (j.value("node_type", "") != "array") w.fail("node_type", "expected \"array\"");
  a.shape = int_list(w, need(w, j, "shape"), "shape");
  const json& dt = need(w, j, "data_type");
  if (!dt.is_string()) w.fail("data_type", "extension data type " + dt.dump() + " is not supported");
  a.dtype = dtype_from_name(w, "data_type", dt.get<std::string>());
  const json& grid = need(w, j, "chunk_grid");
  if (grid.value("name", "") != "regular") w.fail("chunk_grid.name", "only \"regular\" chunk grids are supported");
  a.chunks = int_list(w, need(w, need(w, grid, "configuration"), "chunk_shape"), "chunk_grid.configuration.chunk_shape");
  if (a.chunks.size() != a.shape.size()) w.fail("chunk_grid.configuration.chunk_shape", "has the wrong number of axes");
  const json& enc = j.value("chunk_key_encoding", json{{"name", "default"}});
  std::string en = enc.value("name", "");
  if (en != "default" && en != "v2") w.fail("chunk_key_encoding.name", "'" + en + "' is not default or v2");
  a.v2_keys = en == "v2";
  std::string sep = enc.value("configuration", json::object()).value("separator", a.v2_keys ? "." : "/");
  if (sep != "." && sep != "/") w.fail("chunk_key_encoding.configuration.separator", "'" + sep + "' is not '.' or '/'");
  a.separator = sep[0];
  a.fill = parse_fill(w, j.contains("fill_value") ? j["fill_value"] : json(), a.dtype);
  a.codecs = parse_v3_chain(w, need(w, j, "codecs"), a.shape.size(), &a.sharding, "codecs");
  if (a.sharding)
    for (size_t i = 0; i < a.chunks.size(); ++i)
      if (a.sharding->inner[i] == 0 || a.chunks[i] % a.sharding->inner[i] != 0)
        w.fail("codecs[0].configuration.chunk_shape", "inner chunks do not divide the shard shape");
  return a;
}

}  // namespace

std::string Array::chunk_key(const std::vector<int64_t>& idx) const {
  std::string k = v2_keys ? "" : "c";
  for (size_t i = 0; i < idx.size(); ++i) {
    if (i > 0 || !v2_keys) k += separator;
    k += std::to_string(idx[i]);
  }
  if (k.empty()) k = "0";
  return join(path, k);
}

int Multiscale::axis(char name) const {
  for (size_t i = 0; i < axes.size(); ++i)
    if (axes[i].name.size() == 1 && axes[i].name[0] == name) return int(i);
  return -1;
}

Array read_array(ObjectStore& store, const std::string& path) {
  std::string k3 = join(path, "zarr.json"), k2 = join(path, ".zarray");
  if (auto j = get_json(store, k3)) return parse_v3(store, path, k3, *j);
  if (auto j = get_json(store, k2)) return parse_v2(store, path, k2, *j);
  throw Error(store.url(path) + ": no Zarr array here (neither .zarray nor zarr.json)");
}

bool looks_like_ome_zarr(ObjectStore& store) {
  // Any Zarr group is taken for one, so that read_multiscale names what is missing.
  return store.get("zarr.json") || store.get(".zattrs") || store.get(".zgroup");
}

Multiscale read_multiscale(ObjectStore& store) {
  Multiscale m;
  json attrs;
  const json* ms = nullptr;
  json root3;
  if (auto j = get_json(store, "zarr.json")) {
    m.zarr_format = 3;
    m.meta_key = "zarr.json";
    attrs = j->value("attributes", json::object());
    if (attrs.contains("ome") && attrs["ome"].is_object()) {
      m.version = attrs["ome"].value("version", "");
      if (attrs["ome"].contains("multiscales")) ms = &attrs["ome"]["multiscales"];
    } else if (attrs.contains("multiscales")) {
      ms = &attrs["multiscales"];
    }
  } else if (auto j2 = get_json(store, ".zattrs")) {
    m.zarr_format = 2;
    m.meta_key = ".zattrs";
    attrs = *j2;
    if (attrs.contains("multiscales")) ms = &attrs["multiscales"];
  } else {
    throw Error(store.url("") + ": not an OME-Zarr image (no .zattrs or zarr.json)");
  }
  m.attributes = attrs;
  Where w{store, m.meta_key};
  if (!ms) w.fail("multiscales", "missing (not an OME-Zarr multiscale image)");
  if (!ms->is_array() || ms->empty()) w.fail("multiscales", "expected a non-empty list");
  const json& img = (*ms)[0];
  if (m.version.empty()) m.version = img.value("version", "");
  const json& axes = need(w, img, "axes");
  if (!axes.is_array() || axes.empty() || axes.size() > 5) w.fail("multiscales[0].axes", "expected 1 to 5 axes");
  for (auto& a : axes) {
    Axis ax;
    if (a.is_string()) {
      ax.name = a.get<std::string>();
    } else if (a.is_object() && a.contains("name")) {
      ax.name = a["name"].get<std::string>();
      ax.type = a.value("type", "");
    } else {
      w.fail("multiscales[0].axes", "entry " + a.dump() + " has no name");
    }
    if (ax.name != "x" && ax.name != "y" && ax.name != "z" && ax.name != "c" && ax.name != "t")
      w.fail("multiscales[0].axes", "axis '" + ax.name + "' is not one of t, c, z, y, x");
    for (auto& prev : m.axes)
      if (prev.name == ax.name) w.fail("multiscales[0].axes", "axis '" + ax.name + "' appears twice");
    m.axes.push_back(ax);
  }
  if (m.axis('x') < 0 || m.axis('y') < 0) w.fail("multiscales[0].axes", "needs at least the axes x and y");
  const size_t nd = m.axes.size();
  // A transformation list's scale, per axis (translations do not change voxel sizes).
  auto scale_of = [&](const json& list, const std::string& field) {
    std::vector<double> s(nd, 1.0);
    if (!list.is_array()) return s;
    for (auto& t : list)
      if (t.value("type", "") == "scale") {
        if (!t.contains("scale") || !t["scale"].is_array() || t["scale"].size() != nd)
          w.fail(field, "scale must have one entry per axis (" + std::to_string(nd) + ")");
        for (size_t i = 0; i < nd; ++i) {
          if (!t["scale"][i].is_number() || !(t["scale"][i].get<double>() > 0))
            w.fail(field, "scale entries must be positive numbers");
          s[i] = t["scale"][i].get<double>();
        }
      }
    return s;
  };
  std::vector<double> global = scale_of(img.value("coordinateTransformations", json()), "multiscales[0].coordinateTransformations");
  const json& ds = need(w, img, "datasets");
  if (!ds.is_array() || ds.empty()) w.fail("multiscales[0].datasets", "expected a non-empty list");
  for (size_t L = 0; L < ds.size(); ++L) {
    const json& d = ds[L];
    if (!d.is_object() || !d.contains("path") || !d["path"].is_string())
      w.fail("multiscales[0].datasets[" + std::to_string(L) + "].path", "missing");
  }
  // The levels' metadata 8 at a time (a round trip each from a remote store), checked in order.
  constexpr size_t kAtOnce = 8;
  std::vector<std::future<Array>> arrays(ds.size());
  auto launch = [&](size_t L) {
    if (L < ds.size())
      arrays[L] = std::async(std::launch::async, [&store, p = ds[L]["path"].get<std::string>()] { return read_array(store, p); });
  };
  for (size_t L = 0; L < kAtOnce; ++L) launch(L);
  for (size_t L = 0; L < ds.size(); ++L) {
    std::string f = "multiscales[0].datasets[" + std::to_string(L) + "]";
    const json& d = ds[L];
    Array a = arrays[L].get();
    launch(L + kAtOnce);
    if (a.shape.size() != nd)
      throw Error(store.url(a.meta_key) + ": field 'shape': has " + std::to_string(a.shape.size()) +
                  " axes, the multiscale's axes are " + std::to_string(nd));
    std::vector<double> s = scale_of(d.value("coordinateTransformations", json()), f + ".coordinateTransformations");
    for (size_t i = 0; i < nd; ++i) s[i] *= global[i];
    // NGFF before 0.4 has no per-level scale: each level then spans level 0's extent.
    if (L > 0 && !d.contains("coordinateTransformations"))
      for (size_t i = 0; i < nd; ++i)
        if (a.shape[i] > 0) s[i] = m.scales[0][i] * double(m.levels[0].shape[i]) / double(a.shape[i]);
    if (L > 0) {
      const Array& p = m.levels.back();
      if (a.dtype != p.dtype)
        throw Error(store.url(a.meta_key) + ": field 'dtype': " + dtype_name(a.dtype) + " differs from level 0's " + dtype_name(p.dtype));
      for (size_t i = 0; i < nd; ++i) {
        const std::string& an = m.axes[i].name;
        bool spatial = an == "x" || an == "y" || an == "z";
        // Each level covers level 0's extent: shape times scale agrees within one voxel.
        double ext0 = double(m.levels[0].shape[i]) * m.scales[0][i], ext = double(a.shape[i]) * s[i];
        bool bad = spatial ? (a.shape[i] > p.shape[i] || a.shape[i] < 1 || std::abs(ext - ext0) > s[i] * (1 + 1e-6))
                           : a.shape[i] != p.shape[i];
        if (bad)
          throw Error(store.url(a.meta_key) + ": field 'shape': axis " + an + " has " + std::to_string(a.shape[i]) +
                      " voxels of size " + std::to_string(s[i]) + ", which contradicts level " + std::to_string(L - 1) +
                      " (" + std::to_string(p.shape[i]) + " voxels) and level 0's extent");
      }
    }
    m.levels.push_back(std::move(a));
    m.scales.push_back(std::move(s));
  }
  return m;
}

}  // namespace gridleap::zarr
