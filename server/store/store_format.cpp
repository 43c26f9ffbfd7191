#include "store/store_format.h"

#include <lz4.h>
#include <zlib.h>
#include <zstd.h>

#include <bit>
#include <cstring>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace gridleap::store {

static_assert(std::endian::native == std::endian::little,
              "the store is little-endian and read by memcpy");

Codec parse_codec(const std::string& name) {
  if (name == "lz4") return Codec::LZ4;
  if (name == "zstd") return Codec::Zstd;
  if (name == "none") return Codec::None;
  throw UsageError("--compress: unknown compression '" + name + "' (expected lz4, zstd or none)");
}

const char* codec_name(Codec c) {
  switch (c) {
    case Codec::None: return "none";
    case Codec::LZ4: return "lz4";
    case Codec::Zstd: return "zstd";
  }
  GL_CHECK(false);
}

std::string header_to_json(const Header& h) {
  nlohmann::json j;
  j["format"] = "gridleap-store";
  j["version"] = kVersion;
  j["dims"] = h.vol.dims;
  j["dtype"] = dtype_name(h.vol.dtype);
  j["spacing"] = h.vol.spacing;
  j["brick"] = h.brick;
  j["ghost"] = h.ghost;
  j["compression"] = codec_name(h.codec);
  j["value_range"] = h.vol.value_range;
  nlohmann::json lv = nlohmann::json::array();
  for (auto& l : h.levels)
    lv.push_back({{"dims", l.dims}, {"halved", l.halved}, {"halvings", l.halvings},
                  {"grid", brick_grid(l.dims, h.brick)}});
  j["levels"] = lv;
  j["metadata"] = h.vol.metadata;
  return j.dump();
}

Header header_from_json(const std::string& text, const std::string& where) {
  Header h;
  try {
    auto j = nlohmann::json::parse(text);
    if (j.at("format").get<std::string>() != "gridleap-store")
      throw Error(where + ": header: not a gridleap store");
    h.vol.dims = j.at("dims").get<Dims3>();
    h.vol.dtype = parse_dtype(j.at("dtype").get<std::string>(), where + ": header dtype");
    h.vol.spacing = j.at("spacing").get<std::array<double, 3>>();
    h.brick = j.at("brick").get<int64_t>();
    h.ghost = j.at("ghost").get<int64_t>();
    h.codec = parse_codec(j.at("compression").get<std::string>());
    h.vol.value_range = j.at("value_range").get<std::array<double, 2>>();
    h.vol.metadata = j.value("metadata", nlohmann::json::object());
    for (auto& l : j.at("levels")) {
      LevelDesc d;
      d.dims = l.at("dims").get<Dims3>();
      d.halved = l.at("halved").get<std::array<bool, 3>>();
      d.halvings = l.at("halvings").get<std::array<int, 3>>();
      h.levels.push_back(d);
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(where + ": malformed store header: " + e.what());
  }
  auto bad = [&](const char* what) { throw Error(where + ": store header: " + what); };
  for (auto d : h.vol.dims)
    if (d < 1) bad("dims must be positive");
  if (h.brick < 16 || h.brick > 256 || (h.brick & (h.brick - 1))) bad("brick is not a power of two in 16..256");
  if (h.ghost < 0 || h.ghost > 16) bad("ghost out of range");
  if (h.levels.empty() || h.levels[0].dims != h.vol.dims) bad("levels do not start at dims");
  return h;
}

namespace {
template <class T>
void put(uint8_t*& p, T v) {
  std::memcpy(p, &v, sizeof v);
  p += sizeof v;
}
template <class T>
T get(const uint8_t*& p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  p += sizeof v;
  return v;
}
}  // namespace

void encode_entry(const IndexEntry& e, uint8_t* out) {
  put(out, e.level);
  for (auto v : e.pos) put(out, v);
  put(out, e.offset);
  put(out, e.csize);
  put(out, e.crc);
  put(out, e.vmin);
  put(out, e.vmax);
}

IndexEntry decode_entry(const uint8_t* in) {
  IndexEntry e;
  e.level = get<uint32_t>(in);
  for (auto& v : e.pos) v = get<uint32_t>(in);
  e.offset = get<uint64_t>(in);
  e.csize = get<uint32_t>(in);
  e.crc = get<uint32_t>(in);
  e.vmin = get<double>(in);
  e.vmax = get<double>(in);
  return e;
}

void encode_footer(const Footer& f, uint8_t* out) {
  put(out, f.index_offset);
  put(out, f.entries);
  put(out, f.index_crc);
  put(out, f.header_crc);
  put(out, kVersion);
  put(out, uint32_t(0));
  std::memcpy(out, kEndMagic, 8);
}

bool decode_footer(const uint8_t* in, Footer& f) {
  if (std::memcmp(in + 32, kEndMagic, 8) != 0) return false;
  f.index_offset = get<uint64_t>(in);
  f.entries = get<uint64_t>(in);
  f.index_crc = get<uint32_t>(in);
  f.header_crc = get<uint32_t>(in);
  return true;
}

uint32_t crc32_of(const void* data, size_t n) {
  uLong c = crc32(0L, Z_NULL, 0);
  auto* p = static_cast<const Bytef*>(data);
  while (n > 0) {
    uInt chunk = uInt(std::min<size_t>(n, 1u << 30));
    c = crc32(c, p, chunk);
    p += chunk;
    n -= chunk;
  }
  return uint32_t(c);
}

void compress(Codec c, const void* raw, size_t n, std::vector<uint8_t>& out) {
  switch (c) {
    case Codec::None:
      out.resize(n);
      std::memcpy(out.data(), raw, n);
      return;
    case Codec::LZ4: {
      GL_CHECK(n <= size_t(LZ4_MAX_INPUT_SIZE));
      out.resize(size_t(LZ4_compressBound(int(n))));
      int r = LZ4_compress_default(static_cast<const char*>(raw), reinterpret_cast<char*>(out.data()),
                                   int(n), int(out.size()));
      GL_CHECK(r > 0);
      out.resize(size_t(r));
      return;
    }
    case Codec::Zstd: {
      out.resize(ZSTD_compressBound(n));
      size_t r = ZSTD_compress(out.data(), out.size(), raw, n, 3);
      GL_CHECK(!ZSTD_isError(r));
      out.resize(r);
      return;
    }
  }
}

bool decompress(Codec c, const void* in, size_t n, void* raw, size_t raw_size) {
  switch (c) {
    case Codec::None:
      if (n != raw_size) return false;
      std::memcpy(raw, in, n);
      return true;
    case Codec::LZ4: {
      int r = LZ4_decompress_safe(static_cast<const char*>(in), static_cast<char*>(raw), int(n),
                                  int(raw_size));
      return r >= 0 && size_t(r) == raw_size;
    }
    case Codec::Zstd: {
      size_t r = ZSTD_decompress(raw, raw_size, in, n);
      return !ZSTD_isError(r) && r == raw_size;
    }
  }
  return false;
}

}  // namespace gridleap::store
